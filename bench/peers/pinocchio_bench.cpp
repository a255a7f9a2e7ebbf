// Pinocchio's C++ on the reference URDFs, the same calls and inputs as
// vs-runtime/benches/robot.rs: RNEA, mass matrix (CRBA), generalized gravity, camera
// pose + body Jacobian (LOCAL frame: linear rows first, like ours) and ABA.
// Built and run by bench/peers/run.py against the headers and libraries of the PyPI
// package `pin` (its cmeel.prefix). Prints one JSON object: median ns per call.
//
// usage: pinocchio_bench URDF CAMERA_FRAME [JOINT=POSITION ...]
// Each JOINT=POSITION locks that joint (pin::buildReducedModel, the other joints at
// their neutral position), as reference/make_panda_reference.py does for the Panda's
// fingers and vs_runtime's UrdfOptions::lock.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Clock = std::chrono::steady_clock;

static constexpr int kStates = 16;

template <typename T>
inline void keep(T const& v) {
  asm volatile("" : : "g"(&v) : "memory");
}

// Median over `samples` of the mean time per call of `iters` calls (states cycled).
template <typename F>
double median_ns(F&& f, int samples = 200) {
  // calibrate: iterations for ~50 µs per sample
  int iters = 1;
  for (;;) {
    auto t0 = Clock::now();
    for (int i = 0; i < iters; ++i) f(i % kStates);
    double dt = std::chrono::duration<double, std::nano>(Clock::now() - t0).count();
    if (dt > 50e3 || iters > (1 << 24)) break;
    iters *= 2;
  }
  std::vector<double> v;
  for (int s = 0; s < samples; ++s) {
    auto t0 = Clock::now();
    for (int i = 0; i < iters; ++i) f(i % kStates);
    v.push_back(std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / iters);
  }
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s URDF CAMERA_FRAME [JOINT=POSITION ...]\n", argv[0]);
    return 2;
  }
  pin::Model model;
  pin::urdf::buildModel(std::string(argv[1]), model);
  if (argc > 3) {
    Eigen::VectorXd q_ref = pin::neutral(model);
    std::vector<pin::JointIndex> locked;
    for (int a = 3; a < argc; ++a) {
      const std::string arg(argv[a]);
      const auto eq = arg.find('=');
      if (eq == std::string::npos || !model.existJointName(arg.substr(0, eq))) {
        std::fprintf(stderr, "bad lock '%s': give JOINT=POSITION with a joint of the URDF\n",
                     argv[a]);
        return 2;
      }
      const auto jid = model.getJointId(arg.substr(0, eq));
      q_ref[model.joints[jid].idx_q()] = std::stod(arg.substr(eq + 1));
      locked.push_back(jid);
    }
    model = pin::buildReducedModel(model, locked, q_ref);
  }
  model.gravity.linear(Eigen::Vector3d(0, 0, -9.81));
  pin::Data data(model);
  const auto frame = model.getFrameId(argv[2]);
  const int n = model.nv;
  // the states of vs-runtime/benches/robot.rs
  std::vector<Eigen::VectorXd> q(kStates), qd(kStates), qdd(kStates), tau(kStates);
  for (int s = 0; s < kStates; ++s) {
    q[s].resize(n);
    qd[s].resize(n);
    qdd[s].resize(n);
    for (int i = 0; i < n; ++i) {
      q[s][i] = 0.3 * i - 0.7 + 0.37 * s - 0.05 * (s * i);
      qd[s][i] = 0.2 - 0.1 * i + 0.03 * s;
      qdd[s][i] = 0.5 - 0.05 * i - 0.02 * s;
    }
    tau[s] = pin::rnea(model, data, q[s], qd[s], qdd[s]);
  }
  pin::Data::Matrix6x J(6, n);
  double rnea = median_ns([&](int s) { keep(pin::rnea(model, data, q[s], qd[s], qdd[s])); });
  double crba = median_ns([&](int s) { keep(pin::crba(model, data, q[s])); });
  double crba_sym = median_ns([&](int s) {
    pin::crba(model, data, q[s]);
    data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
    keep(data.M);
  });
  double grav = median_ns([&](int s) { keep(pin::computeGeneralizedGravity(model, data, q[s])); });
  double jac = median_ns([&](int s) {
    J.setZero();
    pin::computeFrameJacobian(model, data, q[s], frame, pin::LOCAL, J);
    pin::updateFramePlacement(model, data, frame);
    keep(J);
    keep(data.oMf[frame]);
  });
  double aba = median_ns([&](int s) { keep(pin::aba(model, data, q[s], qd[s], tau[s])); });
  std::printf(
      "{\"nv\": %d, \"rnea\": %.2f, \"crba\": %.2f, \"crba_symmetric\": %.2f, "
      "\"gravity\": %.2f, \"camera_pose_jacobian\": %.2f, \"aba\": %.2f}\n",
      n, rnea, crba, crba_sym, grav, jac, aba);
  return 0;
}
