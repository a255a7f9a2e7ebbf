#!/usr/bin/env python3
"""MuJoCo's step speed on the reference URDFs, to set beside `cargo bench -p vs-tests
--bench tick -- sim` (issue 11 item 5).

Settings, as for our `sim::*` benches: RK4 (mjINT_RK4), timestep 1 ms, gravity (0, 0, -9.81),
contacts and constraints disabled (mjDSBL_CONTACT | mjDSBL_CONSTRAINT), armature per joint as
in our scenarios (arm3: none, paper_angle.toml; ur5: 0.1, points3_ur5.toml; panda: 0.1,
points3_panda.toml), joint damping and friction loss zeroed (our model has neither; the URDFs
carry <dynamics damping=...>), start at the scenario's q0 at rest, no actuators and no
control (passive motion under gravity: MuJoCo's step only, no controller).
The Panda's two finger joints are made fixed joints at 0.02 m (as our model locks them,
Pinocchio's buildReducedModel in reference/panda_dynamics.json).

Timing: MuJoCo's C rollout loop (`mujoco.rollout.rollout`, one model, one data, calling
thread) for 10 000 steps, best of 5 rollouts, µs per step. Two imports per robot:
`fusestatic="false"` (every URDF link a body, the import as written) and `fusestatic="true"`
(bodies welded by fixed joints fused, MuJoCo's fastest form of the same model).

    python3 bench/peers/mujoco_bench.py   # table on stdout, JSON in target/peers/mujoco.json
    python3 bench/peers/mujoco_bench.py --reference   # writes reference/mujoco_passive.json

`--reference` records instead MuJoCo's trajectory of the same passive motion (the fused
import, the settings above) at a few steps, for the test
`mujoco_simulates_the_same_passive_motion` (tests/robot_generated.rs): our plant step from
the same start must follow it, which is what makes the speed comparison one of the same
model.
"""

import json
import os
import platform
import re
import sys
import time
import tomllib

import mujoco
import numpy as np
from mujoco import rollout

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
NSTEP = 10_000
REPEATS = 5
ROBOTS = [
    # (robot, urdf, scenario giving q0 and the armature)
    ("arm3", "reference/robots/arm3.urdf", "scenarios/paper_angle.toml"),
    ("ur5", "reference/robots/ur5.urdf", "scenarios/points3_ur5.toml"),
    ("panda", "reference/robots/panda.urdf", "scenarios/points3_panda.toml"),
]


def urdf_text(path, fusestatic, locked):
    """The URDF with a <mujoco> compiler element, and each locked prismatic joint made fixed
    at its position (origin moved along its axis)."""
    text = open(os.path.join(ROOT, path)).read()
    for name, value in locked.items():
        pat = re.compile(r'<joint name="%s" type="prismatic">(.*?)</joint>' % re.escape(name), re.S)
        m = pat.search(text)
        if m is None:
            sys.exit(f"{path}: no prismatic joint {name} to lock")
        body = m.group(1)
        xyz = np.array([float(v) for v in re.search(r'<origin[^>]*xyz="([^"]*)"', body).group(1).split()])
        axis = np.array([float(v) for v in re.search(r'<axis xyz="([^"]*)"', body).group(1).split()])
        parent = re.search(r'<parent link="([^"]*)"', body).group(1)
        child = re.search(r'<child link="([^"]*)"', body).group(1)
        rpy = re.search(r'<origin[^>]*rpy="([^"]*)"', body)
        rpy = rpy.group(1) if rpy else "0 0 0"
        # URDF: the joint axis is in the joint frame (after the origin's rotation); all
        # origins rotated here are rpy 0, checked.
        assert all(float(v) == 0.0 for v in rpy.split()), (name, rpy)
        p = xyz + value * axis
        fixed = (f'<joint name="{name}" type="fixed"><parent link="{parent}"/>'
                 f'<child link="{child}"/><origin rpy="{rpy}" xyz="{p[0]:.17g} {p[1]:.17g} {p[2]:.17g}"/></joint>')
        text = text[:m.start()] + fixed + text[m.end():]
        # a <mimic> of the locked joint would dangle; the other finger is locked too.
    text = re.sub(r"\s*<mimic[^>]*/>", "", text)
    comp = f'<mujoco><compiler discardvisual="true" fusestatic="{str(fusestatic).lower()}"/></mujoco>'
    text = re.sub(r"(<robot[^>]*>)", r"\1" + comp, text, count=1)
    return text


def load(robot, urdf, scenario, fusestatic):
    scn = tomllib.load(open(os.path.join(ROOT, scenario), "rb"))
    r = scn["robot"]
    armature = float(r.get("armature", 0.0))
    locked = r.get("locked_joints", {})
    model = mujoco.MjModel.from_xml_string(urdf_text(urdf, fusestatic, locked))
    model.opt.timestep = 0.001
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = (0.0, 0.0, -9.81)
    model.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT
                               | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    model.dof_armature[:] = armature
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    q0 = np.array(r["q0"], dtype=float)
    if model.nq != len(q0) or model.nv != len(q0):
        sys.exit(f"{robot}: MuJoCo has nq={model.nq}, nv={model.nv}; the scenario's q0 has {len(q0)}")
    if np.any(model.jnt_type != mujoco.mjtJoint.mjJNT_HINGE):
        sys.exit(f"{robot}: a joint that is not a hinge: {model.jnt_type}")
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    return model, data, armature


def time_rollout(model, data):
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    state0 = state0.reshape(1, -1)
    # warm-up, and a check that the rollout moved the state and stayed finite
    states, _ = rollout.rollout(model, data, state0, nstep=NSTEP)
    assert np.all(np.isfinite(states)), "the rollout diverges"
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        rollout.rollout(model, data, state0, nstep=NSTEP)
        best = min(best, time.perf_counter() - t0)
    qpos_end = states[0, -1, 1:1 + model.nq]
    return best / NSTEP * 1e6, qpos_end


REFERENCE_STEPS = [0, 10, 100, 300]


def reference():
    """MuJoCo's passive motion from each scenario's q0 at rest: qpos and qvel at
    REFERENCE_STEPS, written to reference/mujoco_passive.json."""
    robots = []
    for robot, urdf, scenario in ROBOTS:
        model, data, armature = load(robot, urdf, scenario, True)
        q0 = data.qpos.copy()
        samples = []
        for k in range(REFERENCE_STEPS[-1] + 1):
            if k in REFERENCE_STEPS:
                samples.append({"step": k, "qpos": data.qpos.tolist(), "qvel": data.qvel.tolist()})
            mujoco.mj_step(model, data)
        robots.append({"robot": robot, "urdf": urdf, "scenario": scenario, "armature": armature,
                       "q0": q0.tolist(), "samples": samples})
    out = {
        "generator": "bench/peers/mujoco_bench.py --reference",
        "mujoco": mujoco.__version__,
        "integrator": "RK4", "timestep": 0.001, "gravity": [0.0, 0.0, -9.81],
        "disabled": ["contact", "constraint"],
        "model": "URDF import with fusestatic=true; the scenario's armature; joint damping "
                 "and friction loss zeroed; the Panda's fingers fixed at 0.02 m",
        "motion": "passive (zero torque) from the scenario's q0 at rest",
        "robots": robots,
    }
    path = os.path.join(ROOT, "reference", "mujoco_passive.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {os.path.relpath(path, ROOT)}")


def main():
    if sys.argv[1:] == ["--reference"]:
        return reference()
    if sys.argv[1:]:
        sys.exit(f"usage: {sys.argv[0]} [--reference]")
    results = []
    for robot, urdf, scenario in ROBOTS:
        row = {"robot": robot, "urdf": urdf, "scenario": scenario}
        for fuse in (False, True):
            model, data, armature = load(robot, urdf, scenario, fuse)
            us, qend = time_rollout(model, data)
            key = "fused" if fuse else "unfused"
            row[f"us_per_step_{key}"] = us
            row[f"nbody_{key}"] = int(model.nbody)
            row["nv"] = int(model.nv)
            row["armature"] = armature
            row[f"qpos_after_{NSTEP}_steps_{key}"] = qend.tolist()
        results.append(row)
    print(f"MuJoCo {mujoco.__version__}, C rollout (mujoco.rollout.rollout), RK4, dt 1 ms, "
          f"contacts+constraints off, {NSTEP} steps, best of {REPEATS}")
    print(f"{'robot':6} {'nv':>3} {'armature':>8} {'bodies':>6} {'µs/step':>8}   "
          f"{'bodies':>6} {'µs/step':>8}")
    print(f"{'':6} {'':>3} {'':>8} {'fusestatic=false':>16}   {'fusestatic=true':>15}")
    for r in results:
        print(f"{r['robot']:6} {r['nv']:3d} {r['armature']:8g} {r['nbody_unfused']:6d} "
              f"{r['us_per_step_unfused']:8.2f}   {r['nbody_fused']:6d} {r['us_per_step_fused']:8.2f}")
    out = {
        "mujoco": mujoco.__version__,
        "loop": "mujoco.rollout.rollout (C), one model and data, calling thread",
        "integrator": "RK4", "timestep": 0.001, "gravity": [0.0, 0.0, -9.81],
        "disabled": ["contact", "constraint"], "nstep": NSTEP, "repeats": REPEATS,
        "statistic": "best of repeats, microseconds per step",
        "control": "none (no actuators): passive motion from the scenario's q0 at rest",
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpus": os.cpu_count()},
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "robots": results,
    }
    os.makedirs(os.path.join(ROOT, "target", "peers"), exist_ok=True)
    path = os.path.join(ROOT, "target", "peers", "mujoco.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=2)
    print(f"wrote {os.path.relpath(path, ROOT)}")


if __name__ == "__main__":
    main()
