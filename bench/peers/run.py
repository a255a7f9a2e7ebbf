#!/usr/bin/env python3
"""The whole benchmark and peer comparison in one command:

    python3 bench/peers/run.py            # everything (about 15-25 min on 2 cores)
    python3 bench/peers/run.py --steps report          # re-render from the last results

Needs Rust (cargo), a C++17 compiler (g++) and Python >= 3.9 with `venv`; everything
else comes from the package registries: a virtual environment `bench/peers/.venv` gets
sympy (through SymForce), SymForce, Pinocchio (`pin`, whose `cmeel.prefix` has the C++
headers and shared libraries), the Eigen and urdfdom headers, MuJoCo and matplotlib from
PyPI; the Rust benches use divan from crates.io.

Steps (`--steps a,b,...`; results of each step go to target/peers/*.json, so a later
step can run alone):

  dump       our polynomials and op counts (measure_builtins) and the feature sizes
  ops        sympy cse and SymForce on the same polynomials; SymForce's C++ (target/peers/cpp)
  sympy_factored  sympy on the factored feature definitions (peers/sympy_factored.py): its
             own derivatives, cse, checked numerically against our polynomials; needs dump
  kernels    Rust vs SymForce C++ of the same functions (bench/peers/kernels, divan)
  pinocchio  Pinocchio's C++ (header-only templates, -O3) on reference/robots/*.urdf
  rust       our divan benches: generation, generated functions, ticks, stored images,
             simulation, robot dynamics
  mujoco     MuJoCo 4.1.0's RK4 step (peers/mujoco_bench.py) and our plant step
             (`tick -- plant`), interleaved MUJOCO_ROUNDS times, best of each; the report's
             "whole step" column also needs the rust step's `sim`
  report     bench/peers/results.md, bench/peers/tick_vs_images.png and the block of
             README.md between <!-- peers:begin --> and <!-- peers:end -->
"""

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
WORK = ROOT / "target" / "peers"
VENV = HERE / ".venv"
REQUIREMENTS = [
    "symforce==0.12.0",  # brings sympy 1.11
    "pin==4.1.0",
    "cmeel-eigen==3.4.1",
    "cmeel-urdfdom-headers==3.0.0",
    "matplotlib",
    "mujoco==4.1.0",
]
# The built-in features: the registry of vs-generated (`vs list --json`), read once
# the release binary exists (see feature_list()); every step iterates over it.
FEATURES = []
FUNCS = ["a_c", "dz_dxi", "y_c", "w_zeta"]
SF_FUNCS = ["z_hat", *FUNCS]
STEPS = ["dump", "ops", "sympy_factored", "kernels", "pinocchio", "rust", "mujoco", "report"]
# seconds per feature for step sympy_factored (a feature over it is reported "timeout")
SF_TIMEOUT = 600
SF_WHY = (
    "what is left above 0.7 is `w_zeta`: W is the list of θ's coefficients, one small "
    "polynomial per entry, with little to share in any form, and sympy's cse is close to "
    "the least this counting allows. points3 (70 against 80): each of its 24 non-zero "
    "outputs (y_i r_2k − ξ_ik, y_i c_2 − ς_i) needs a multiplication and an addition of "
    "its own (48) and the sums the three points share (the 8 entries of K̄R and K̄c) at "
    "least 16 more, so about 64 is the floor, above 0.7 × 80 = 56; line (85 against 99) "
    "gets to 70 only with R(c × w) = (Rc) × (Rw), an identity of rotations that the "
    "generated code does not assume (it stays exact for any R, docs/generator.md), and "
    "0.7 × 99 = 69; angle, angle_persp, centroid and area_paper's θ_b are within 0.76–1.0 "
    "of sympy, each entry a short product of shared factors. The big functions (a_c, "
    "dz_dxi, y_c) are at 0.19–0.53 of sympy: the total is theirs")
BEGIN, END = "<!-- peers:begin -->", "<!-- peers:end -->"


def log(msg):
    print(f"[peers {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def venv_python():
    return VENV / "bin" / "python"


def ensure_venv():
    """Creates bench/peers/.venv with REQUIREMENTS and re-runs this script inside it."""
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    stamp = VENV / "requirements.stamp"
    want = "\n".join(REQUIREMENTS)
    if not (venv_python().exists() and stamp.exists() and stamp.read_text() == want):
        log(f"creating {VENV} and installing {', '.join(REQUIREMENTS)} from PyPI")
        subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
        subprocess.check_call([str(venv_python()), "-m", "pip", "install", "-q", "--upgrade", "pip"])
        subprocess.check_call([str(venv_python()), "-m", "pip", "install", "-q", *REQUIREMENTS])
        stamp.write_text(want)
    os.execv(str(venv_python()), [str(venv_python()), str(Path(__file__).resolve()), *sys.argv[1:]])


def run(cmd, env=None, out=None, cwd=ROOT):
    log(" ".join(str(c) for c in cmd))
    e = dict(os.environ)
    e.update(env or {})
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, env=e, text=True,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    if out:
        Path(out).write_text(p.stdout)
    if p.returncode != 0:
        sys.stdout.write(p.stdout[-6000:])
        sys.exit(f"command failed ({p.returncode}): {' '.join(str(c) for c in cmd)}")
    return p.stdout


def save(name, data):
    (WORK / f"{name}.json").write_text(json.dumps(data, indent=1))


def load(name):
    p = WORK / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


# ---------------------------------------------------------------- divan output parsing

UNITS = {"ps": 1e-3, "ns": 1.0, "µs": 1e3, "us": 1e3, "ms": 1e6, "s": 1e9}


def parse_divan(text):
    """{"a::b::c": median ns} from divan's tree table."""
    res = {}
    stack = []
    started = False
    for line in text.splitlines():
        if line.startswith("Timer precision"):
            started = True
            continue
        if not started or "│" not in line:
            continue
        if not line[0] in "│├╰ ":
            # the binary's header line: `name  fastest │ slowest │ ...`
            stack = []
            continue
        k = 0
        while k < len(line) and line[k] in "│├╰─ ":
            k += 1
        depth = k // 3
        cols = [c.strip() for c in line[k:].split("│")]
        name = cols[0].split()[0]
        stack = stack[:depth - 1] + [name]
        if len(cols) >= 3 and cols[2]:
            v, unit = cols[2].split()
            res["::".join(stack)] = float(v) * UNITS[unit]
    return res


# ---------------------------------------------------------------- steps

def step_dump():
    out = run(["cargo", "test", "--release", "-p", "vs-derive", "--lib", "measure_builtins",
               "--", "--ignored", "--nocapture"],
              env={"VS_DUMP_JSON": str(WORK / "builtins.json")})
    (WORK / "measure_builtins.txt").write_text(out)
    run(["cargo", "build", "--release", "-p", "vs-cli"])
    feats = {}
    for f in FEATURES:
        d = json.loads(run([ROOT / "target/release/vs", "inspect", f, "--json"]))
        feats[f] = {"nl": d["lambda_dim"], "m": d["m"], "p": d["theta_dim"],
                    "ns": sum(x["len"] for x in d["measured"])}
    save("features", feats)


def step_ops():
    import symforce

    symforce.set_epsilon_to_zero()  # polynomials: no divisions, no epsilon needed
    import sympy

    sys.path.insert(0, str(HERE))
    import opcount

    feats = load("features")
    data = {d["name"]: d for d in json.loads((WORK / "builtins.json").read_text())}
    cpp = WORK / "cpp"
    cpp.mkdir(parents=True, exist_ok=True)
    for old in cpp.glob("*.h"):
        old.unlink()
    rows, wrappers = [], []
    for f in FEATURES:
        d = feats[f]
        lay = opcount.Layout(d["nl"], d["ns"], d["m"], d["p"])
        for fn in FUNCS:
            e = data[f"{f}::{fn}"]
            s = opcount.sympy_cse(sympy, e)
            sf, wrapper = opcount.symforce_function(sympy, e, f, fn, lay, cpp)
            wrappers.append(wrapper)
            rows.append({"feature": f, "function": fn, "terms": sum(len(o) for o in e["outputs"]),
                         "ours": e["ops"], "ours_detail": e["ops_detail"],
                         "sympy": s, "symforce": sf})
            log(f"{f}::{fn}: ours {e['ops']}, sympy cse {s['total']}, SymForce {sf['total']} "
                f"(reported {sf['reported']})")
    (cpp / "kernels.cpp").write_text(
        "// Generated by bench/peers/run.py: SymForce's functions behind the Rust signatures.\n"
        "#include <Eigen/Core>\n" + "\n".join(wrappers))
    save("ops", {"rows": rows, "sympy_version": sympy.__version__,
                 "symforce_version": symforce.__version__})


def step_sympy_factored():
    """sympy on the factored .vs definitions, one process per feature (timeout each)."""
    import concurrent.futures

    import sympy

    dump = WORK / "builtins.json"
    if not dump.exists():
        sys.exit("step sympy_factored needs target/peers/builtins.json: run step dump first")
    run(["cargo", "build", "--release", "-p", "vs-cli"])
    sfdir = WORK / "sympy_factored"
    sfdir.mkdir(parents=True, exist_ok=True)
    ours = {}
    for f in FEATURES:
        for form, extra in [("raw", ["--raw"]), ("reduced", [])]:
            text = run([ROOT / "target/release/vs", "inspect", f, "--json", *extra])
            (sfdir / f"{f}.{form}.inspect.json").write_text(text)
            ops = json.loads(text)["ops"]
            ours.setdefault(f, {})[form] = {fn: sum(ops[fn].values()) for fn in SF_FUNCS}

    def one(f):
        out = sfdir / f"{f}.result.json"
        if out.exists():
            out.unlink()
        cmd = [sys.executable, HERE / "sympy_factored.py", f, "--dump", dump,
               "--raw-inspect", sfdir / f"{f}.raw.inspect.json",
               "--inspect", sfdir / f"{f}.reduced.inspect.json", "--out", out]
        t0 = time.time()
        try:
            p = subprocess.run([str(c) for c in cmd], cwd=ROOT, text=True, timeout=SF_TIMEOUT,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        except subprocess.TimeoutExpired as e:
            text = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
            (sfdir / f"{f}.log").write_text(text)
            return f, {"timeout": SF_TIMEOUT}, time.time() - t0
        (sfdir / f"{f}.log").write_text(p.stdout)
        if p.returncode != 0:
            sys.stdout.write(p.stdout[-4000:])
            return f, {"error": p.stdout.strip().splitlines()[-1] if p.stdout.strip()
                       else f"exit {p.returncode}"}, time.time() - t0
        return f, json.loads(out.read_text()), time.time() - t0

    t0 = time.time()
    res = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as ex:
        for f, r, dt in ex.map(one, FEATURES):
            res[f] = r
            if "timeout" in r:
                log(f"sympy factored {f}: timeout after {SF_TIMEOUT} s")
            elif "error" in r:
                log(f"sympy factored {f}: FAILED: {r['error']}")
            else:
                log(f"sympy factored {f}: " + ", ".join(
                    f"{fn} {r['forms']['raw'][fn]['total']} (ours raw {ours[f]['raw'][fn]})"
                    for fn in SF_FUNCS) + f"; {dt:.0f} s")
    bad = [f"{f}: {r['error']}" for f, r in res.items() if "error" in r]
    if bad:
        sys.exit("sympy_factored: " + "; ".join(bad))
    save("sympy_factored", {"features": res, "ours": ours, "sympy_version": sympy.__version__,
                            "seconds": time.time() - t0, "timeout": SF_TIMEOUT,
                            "date": f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC"})


def cmeel_prefix():
    import cmeel

    return Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix"


def step_kernels():
    pre = cmeel_prefix()
    env = {"VS_PEERS_CPP": str(WORK / "cpp"), "VS_PEERS_EIGEN": str(pre / "include" / "eigen3"),
           "CARGO_TARGET_DIR": str(WORK / "kernels-target")}
    res, out = bench_min(["cargo", "bench", "--manifest-path", HERE / "kernels" / "Cargo.toml",
                          "--", *SAMPLE], "kernels", env=env)
    if "agree between Rust and SymForce" not in out:
        sys.exit("kernels: the numerical check did not run")
    save("kernels", res)


# The robots of step pinocchio with the joints locked (pin.buildReducedModel), as in
# reference/*_dynamics.json and vs-runtime/benches/robot.rs.
PIN_ROBOTS = [("arm3", {}), ("ur5", {}),
              ("panda", {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})]


def step_pinocchio():
    import pinocchio

    pre = cmeel_prefix()
    exe = WORK / "pinocchio_bench"
    src = HERE / "pinocchio_bench.cpp"
    cxx = os.environ.get("CXX", "g++")
    if not exe.exists() or exe.stat().st_mtime < src.stat().st_mtime:
        defs = ["BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
                "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12",
                "PINOCCHIO_WITH_URDFDOM", "PINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3",
                "PINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0",
                "PINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0", "NDEBUG"]
        inc = [pre / "include", pre / "include/eigen3", pre / "include/urdfdom_headers",
               pre / "include/urdfdom"]
        run([cxx, "-O3", "-std=c++17", *[f"-D{d}" for d in defs], *[f"-I{i}" for i in inc],
             src, "-o", exe, f"-L{pre / 'lib'}", f"-Wl,-rpath,{pre / 'lib'}",
             "-lpinocchio_parsers", "-lpinocchio_default", "-lurdfdom_model", "-lconsole_bridge"])
    res = {"version": pinocchio.__version__, "compiler": run([cxx, "--version"]).splitlines()[0]}
    for robot, locks in PIN_ROBOTS:
        urdf = ROOT / "reference" / "robots" / f"{robot}.urdf"
        lock_args = [f"{j}={v}" for j, v in locks.items()]
        runs = [json.loads(run([exe, urdf, "camera", *lock_args])) for _ in range(REPEAT)]
        res[robot] = {k: min(r[k] for r in runs) for k in runs[0]}
        # the same calls from Python (binding overhead included: an upper bound only)
        import timeit

        import numpy as np

        model = pinocchio.buildModelFromUrdf(str(urdf))
        if locks:
            q_ref = pinocchio.neutral(model)
            for j, v in locks.items():
                q_ref[model.joints[model.getJointId(j)].idx_q] = v
            model = pinocchio.buildReducedModel(
                model, [model.getJointId(j) for j in locks], q_ref)
        data = model.createData()
        n = model.nv
        q = np.array([0.3 * i - 0.7 for i in range(n)])
        qd = np.array([0.2 - 0.1 * i for i in range(n)])
        qdd = np.array([0.5 - 0.05 * i for i in range(n)])
        py = {}
        for name, fn in [("rnea", lambda: pinocchio.rnea(model, data, q, qd, qdd)),
                         ("crba", lambda: pinocchio.crba(model, data, q)),
                         ("gravity", lambda: pinocchio.computeGeneralizedGravity(model, data, q))]:
            best = min(timeit.repeat(fn, number=20000, repeat=5)) / 20000
            py[name] = best * 1e9
        res[robot]["python"] = py
    save("pinocchio", res)


# Fixed iterations per sample for the sub-µs benches: divan's calibration sometimes
# settles on one iteration per sample after a slow first call (page faults, a busy
# machine), and then the 20 ns timer precision dominates the median.
SAMPLE = ["--sample-size", "64"]
# Other work on the same 2 cores makes single runs noisy: each bench binary runs REPEAT
# times and the tables show, per benchmark, the smallest of the medians.
REPEAT = 3
RUST_BENCHES = [
    ("generate", ["-p", "vs-derive", "--bench", "generate"], []),
    # the generator's CPU time: its worker threads off (VS_DERIVE_THREADS, limits::threads)
    ("generate_1thread", ["-p", "vs-derive", "--bench", "generate"], ["builder_all"]),
    ("generated", ["-p", "vs-tests", "--bench", "generated"], SAMPLE),
    ("controller", ["-p", "vs-tests", "--bench", "controller"], SAMPLE),
    ("sim", ["-p", "vs-tests", "--bench", "tick"], ["sim"]),
    ("robot", ["-p", "vs-runtime", "--bench", "robot"], SAMPLE),
]


def bench_min(cmd, name, env=None):
    """Runs a divan bench REPEAT times; the smallest median of each benchmark."""
    best = {}
    for k in range(REPEAT):
        out = run(cmd, env=env, out=WORK / f"bench_{name}.{k}.txt")
        for key, v in parse_divan(out).items():
            best[key] = min(v, best.get(key, v))
    return best, out


def step_rust(only=None):
    res = load("rust") or {}
    for name, args, filt in RUST_BENCHES:
        if only and name not in only:
            continue
        env = dict(os.environ, VS_DERIVE_THREADS="1") if name.endswith("_1thread") else None
        res[name], _ = bench_min(["cargo", "bench", *args, "--", *filt], name, env=env)
    save("rust", res)
    save("machine", {"text": machine()})


# MuJoCo against our plant step: rounds of (mujoco_bench.py, `plant::*`), interleaved so
# that both see the same machine load; the best of each over the rounds.
MUJOCO_ROUNDS = 4
# each reference robot and the `sim::*` bench of its scenario (the "whole step" column:
# one simulated second at 1 ms, controller, camera and log included)
MUJOCO_ROBOTS = [
    ("arm3", "sim::arm3_angle_ctrl27ms_1s"),
    ("ur5", "sim::ur5_points3_ctrl5ms_1s"),
    ("panda", "sim::panda_points3_ctrl5ms_1s"),
]


def step_mujoco():
    """MuJoCo 4.1.0's RK4 step (bench/peers/mujoco_bench.py, its settings in its docstring)
    and our plant step (`cargo bench -p vs-tests --bench tick -- plant`: RK4 at 1 ms of the
    generated forward dynamics, passive from the scenario's q0 at rest, as MuJoCo runs),
    MUJOCO_ROUNDS times interleaved."""
    best = {}
    mj = None
    for k in range(MUJOCO_ROUNDS):
        run([venv_python(), HERE / "mujoco_bench.py"], out=WORK / f"mujoco.{k}.txt")
        mj = load("mujoco")
        for r in mj["robots"]:
            for form in ("fused", "unfused"):
                key = f"mujoco_{form}::{r['robot']}"
                best[key] = min(r[f"us_per_step_{form}"] * 1e3, best.get(key, float("inf")))
        out = run(["cargo", "bench", "-p", "vs-tests", "--bench", "tick", "--", "plant"],
                  out=WORK / f"bench_plant.{k}.txt")
        for key, v in parse_divan(out).items():
            robot = key.split("::")[-1].split("_")[0]
            best[f"ours::{robot}"] = min(v / 1000, best.get(f"ours::{robot}", float("inf")))
    save("mujoco_vs_plant", {"rounds": MUJOCO_ROUNDS, "ns_per_step": best,
                             "mujoco": mj["mujoco"] if mj else None})


# ---------------------------------------------------------------- report

def fmt_ns(x):
    if x is None:
        return "–"
    if x >= 1e6:
        return f"{x / 1e6:.2f} ms"
    if x >= 1e4:
        return f"{x / 1e3:.1f} µs"
    if x >= 1e3:
        return f"{x / 1e3:.2f} µs"
    return f"{x:.0f} ns" if x >= 100 else f"{x:.1f} ns"


def machine():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = "?"
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal"):
                mem = f"{int(line.split()[1]) / 2**20:.0f} GiB"
    except OSError:
        pass
    rustc = run(["rustc", "--version"]).strip()
    return (f"{cpu}, {os.cpu_count()} cores, {mem}, {platform.system()} {platform.release()}; "
            f"{rustc}; {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC")


def verdict(ok):
    return "**met**" if ok else "**missed**"


def report():
    ops, kern, pin, rust = load("ops"), load("kernels"), load("pinocchio"), load("rust") or {}
    L = []
    mach = (load("machine") or {}).get("text") or machine()
    L.append(f"Machine: {mach}. Produced by `python3 bench/peers/run.py` "
             "(raw divan output in `target/peers/`). Times: divan medians; each bench "
             f"binary runs {REPEAT} times and the smallest median is shown (the 2 cores are "
             "shared with other work, single numbers still move by ~10 %).")
    L.append("")
    targets = []

    # --- op counts
    sfr = load("sympy_factored")
    if ops:
        L.append("### Operation counts: ours vs sympy `cse` vs SymForce")
        L.append("")
        L.append(f"Two sympy inputs. **sympy cse** (expanded input) and SymForce get our "
                 f"expanded polynomials of each generated function (our model of the DSL file, "
                 f"same p/z split, in the generated θ: the reduced θ_b for angle_persp, "
                 f"centroid, area_paper and area_det), given to sympy {ops['sympy_version']} "
                 f"`cse` (all outputs of a function together) and to SymForce "
                 f"{ops['symforce_version']}'s C++ codegen (its own cse): a weak baseline, since "
                 "a sympy user would not expand. **sympy cse, factored input** (step "
                 "`sympy_factored`, `bench/peers/sympy_factored.py`) is the fairer one: each "
                 "feature written in sympy from the factorization of its `.vs` file, ξ, η, ς, "
                 "γ as Taylor coefficients (sympy `diff` of the factored p, z at λ = 0, never "
                 "`expand`), twist partials by sympy's chain rule through R and c, A_c, "
                 "∂ẑ/∂ξ, Y_c, W, ζ as in vs-derive/src/derive.rs, then `cse` over all outputs of "
                 "a function (sympy's default `cse`; `cse(optimizations='basic')` is run too, "
                 "sometimes smaller, sometimes larger: its effect is in the targets row); "
                 "every output (the cse result that is counted) is checked against "
                 "our polynomials at 3 random points (R a rotation, measured signals from a "
                 "geometry; 1e-9 of the largest output) before it is counted. Its θ is the raw "
                 "monomials, what a sympy user gets by collecting monomials, so it is compared "
                 "with our raw form (`vs gen --raw`, column *ours raw θ*); the reduced θ_b "
                 "needs our identifiability analysis: the same sympy derivation restricted to "
                 "our base columns is in brackets [θ_b], its ratio against our reduced count "
                 "(column *ours*). One counting rule for all (`Ops` in vs-derive/src/expr.rs): "
                 "a k-ary sum is k − 1 adds (a subtraction is an add), a k-ary product k − 1 "
                 "muls, a numeric factor other than ±1 one mul, negation free, `x^e` "
                 "vs-derive's addition chain, one div per division, one per sqrt, each common "
                 "subexpression once. SymForce's self-reported count (sympy `count_ops`, "
                 "negations included) is in brackets.")
        L.append("")
        L.append("| feature | function | terms | ours | sympy cse | SymForce [own] | ours / sympy "
                 "| ours / SymForce | ours raw θ | sympy cse, factored input [θ_b] "
                 "| ours raw / factored [θ_b] |")
        L.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")

        def factored(feature, fn):
            """(ours raw, factored raw, ours reduced or None, factored reduced) or a note."""
            if not sfr:
                return None
            r = sfr["features"].get(feature)
            if r is None or "forms" not in r:
                return "timeout" if r and "timeout" in r else None
            ours_raw = sfr["ours"][feature]["raw"][fn]
            fr = r["forms"]["raw"][fn]["total"]
            best_basic[0] = min(fr, r["forms"]["raw"][fn].get("basic", {}).get("total", fr))
            red = r["forms"].get("reduced")
            if red:
                return ours_raw, fr, sfr["ours"][feature]["reduced"][fn], red[fn]["total"]
            return ours_raw, fr, None, None

        best_basic = [0]
        totb = [0, 0]
        above_b = 0

        worst = 0.0
        above = []
        above_f, above_fb, n_f = [], [], 0
        tot = [0, 0, 0]
        totf = [0, 0, 0, 0]
        # the generated parameterization: θ_b for the reduced features, raw θ otherwise
        totg = [0, 0]
        timeouts = set()
        for r in ops["rows"]:
            o, s, f = r["ours"], r["sympy"]["total"], r["symforce"]["total"]
            tot[0] += o
            tot[1] += s
            tot[2] += f
            rs, rf = o / s if s else 0, o / f if f else 0
            worst = max(worst, rs)
            if rs > 0.7:
                above.append(f"{r['feature']}::{r['function']} {rs:.2f}")
            fc = factored(r["feature"], r["function"])
            name = f"{r['feature']}::{r['function']}"
            if fc is None:
                cells = "– | – | –"
            elif fc == "timeout":
                timeouts.add(r["feature"])
                cells = "– | timeout | –"
            else:
                orw, fr, ored, fred = fc
                n_f += 1
                totf[0] += orw
                totf[1] += fr
                if fred is not None:
                    totf[2] += ored
                    totf[3] += fred
                totg[0] += orw if fred is None else ored
                totg[1] += fr if fred is None else fred
                if orw / fr > 0.7:
                    above_f.append(f"{name} {orw / fr:.2f}")
                totb[0] += orw
                totb[1] += best_basic[0]
                above_b += orw / best_basic[0] > 0.7
                cells = f"{orw} | {fr}"
                if fred is not None:
                    cells += f" [{fred}]"
                cells += f" | {orw / fr:.2f}"
                if fred is not None:
                    cells += f" [{ored / fred:.2f}]"
                    if ored / fred > 0.7:
                        above_fb.append(f"{name} {ored / fred:.2f}")
            L.append(f"| {r['feature']} | {r['function']} | {r['terms']} | {o} | {s} | "
                     f"{f} [{r['symforce']['reported']}] | {rs:.2f} | {rf:.2f} | {cells} |")
        ftot = (f"**{totf[0]}** | **{totf[1]}** | **{totf[0] / totf[1]:.2f}**" if n_f
                else "| |")
        L.append(f"| **all** | | | **{tot[0]}** | **{tot[1]}** | **{tot[2]}** | "
                 f"**{tot[0] / tot[1]:.2f}** | **{tot[0] / tot[2]:.2f}** | {ftot} |")
        L.append("")
        if sfr:
            zs = []
            for feat in FEATURES:
                fc = factored(feat, "z_hat")
                if isinstance(fc, tuple):
                    zs.append(f"{feat} {fc[0]} / {fc[1]}"
                              + (f" [θ_b {fc[2]} / {fc[3]}]" if fc[3] is not None else ""))
            L.append(f"`z_hat` (factored step only), ours raw / sympy factored: {', '.join(zs)}. "
                     f"Step `sympy_factored` ({sfr['date']}, sympy {sfr['sympy_version']}): "
                     f"{sfr['seconds']:.0f} s of sympy (derivation, cse, check) for the nine features, "
                     "two processes at a time, "
                     f"timeout {sfr['timeout']:.0f} s per feature"
                     + (f" (timed out: {', '.join(sorted(timeouts))})" if timeouts else
                        " (none timed out)") + ".")
            L.append("")
        targets.append(("ops per generated function ≤ 0.7 × sympy cse (expanded input)",
                        f"all 36 together {tot[0] / tot[1]:.2f}; "
                        f"{len(ops['rows']) - len(above)} of {len(ops['rows'])} functions ≤ 0.7"
                        + (f"; above: {', '.join(above)}" if above else ""), not above,
                        "the functions above 0.7 are the smallest ones, where the expanded "
                        "form leaves little to share: `dz_dxi` of the point features (one "
                        "short product per output, equal for all three tools) and `w_zeta` "
                        "(W is the list of θ's coefficients, each a small polynomial of its own)"))
        if n_f:
            ok = not above_f and not timeouts
            targets.append((
                "ops per generated function ≤ 0.7 × sympy cse, factored input (raw θ both)",
                f"all {n_f} together {totf[0] / totf[1]:.2f}; {n_f - len(above_f)} of {n_f} "
                "functions ≤ 0.7" + (f"; above: {', '.join(above_f)}" if above_f else "")
                + (f"; timeout: {', '.join(sorted(timeouts))}" if timeouts else "")
                + (f"; in the generated parameterization (θ_b for the reduced features, "
                   f"against the same sympy derivation in θ_b): all {n_f} together "
                   f"{totg[0] / totg[1]:.2f} ({totg[0]} against {totg[1]})" if totf[3] else "")
                + (f"; the four reduced features in θ_b against the same sympy derivation "
                   f"in θ_b: together {totf[2] / totf[3]:.2f}"
                   + (f", above 0.7: {', '.join(above_fb)}" if above_fb else ", all ≤ 0.7")
                   if totf[3] else "")
                + (f"; against the better of sympy's default cse and "
                   f"`cse(optimizations='basic')` per function (raw θ): together "
                   f"{totb[0] / totb[1]:.2f}, {n_f - above_b} of {n_f} ≤ 0.7" if totb[1] else ""),
                ok, SF_WHY))

    # --- Rust vs SymForce C++
    if kern:
        L.append("### Generated Rust vs SymForce's generated C++ (ns per call)")
        L.append("")
        L.append("Same functions, same inputs, one divan run (`bench/peers/kernels`); the "
                 "C++ is SymForce's output behind `extern \"C\"` wrappers with our input "
                 "layout, compiled by the `cc` crate at -O3 (no -march=native, like the Rust); "
                 "outputs checked equal (to 1e-6 of the largest output: the area features' expanded and factored forms round differently) before timing. `tick kernel` = the "
                 "four in a row. Ratio = Rust / C++ (target ≤ 0.5).")
        L.append("")
        L.append("| feature | " + " | ".join(f"{fn} Rust / C++" for fn in FUNCS)
                 + " | tick kernel Rust / C++ | ratio |")
        L.append("|---|" + "---:|" * (len(FUNCS) + 2))
        worst = 0.0
        worst_fn = (0.0, "")
        slow_fns = []
        for f in FEATURES:
            cells = []
            for fn in FUNCS + ["tick_kernel"]:
                a = kern.get(f"{f}::bench_rust::{fn}")
                b = kern.get(f"{f}::bench_symforce::{fn}")
                cells.append(f"{fmt_ns(a)} / {fmt_ns(b)}")
                if fn != "tick_kernel" and a and b:
                    if a / b > worst_fn[0]:
                        worst_fn = (a / b, f"{f}::{fn}")
                    if a / b > 0.5:
                        slow_fns.append(f"{f}::{fn} {a / b:.2f}")
                if fn == "tick_kernel" and a and b:
                    ratio = a / b
                    worst = max(worst, ratio)
            L.append(f"| {f} | " + " | ".join(cells) + f" | {ratio:.2f} |")
        L.append("")
        targets.append(("tick kernel (the four functions) ≤ ½ SymForce C++ on every feature",
                        f"worst Rust / C++ {worst:.2f}", worst <= 0.5))
        targets.append(("each of the 36 functions ≤ ½ SymForce C++",
                        f"{len(slow_fns)} of 36 above ½"
                        + (f": {', '.join(slow_fns)}" if slow_fns else ""),
                        not slow_fns,
                        "small functions (a few to 50 ns) whose op counts are close to "
                        "SymForce's (see the op table, e.g. the `w_zeta`s); on the four "
                        "together every feature is below ½"))

    # --- dynamics vs Pinocchio
    rb = rust.get("robot", {})
    if pin:
        L.append("### Robot model vs Pinocchio's C++ (ns per call)")
        L.append("")
        L.append(f"Pinocchio {pin['version']} C++ (the `pin` wheel's headers, templates "
                 f"compiled by {pin['compiler']} at -O3 in `bench/peers/pinocchio_bench.cpp`), "
                 "same URDFs and the same 16 cycled states as `vs-runtime/benches/robot.rs`. "
                 "The table shows C++ timings; Pinocchio from Python (binding overhead, an "
                 "upper bound only) in brackets. Camera Jacobian: ours is pose + body "
                 "Jacobian from one pass, Pinocchio's `computeFrameJacobian(LOCAL)` + "
                 "`updateFramePlacement`. Mass matrix: Pinocchio's CRBA fills the upper "
                 "triangle only.")
        L.append("")
        L.append("| robot | quantity | ours | Pinocchio C++ [Python] | ours / Pinocchio |")
        L.append("|---|---|---:|---:|---:|")
        worst = 0.0
        for robot in [r for r, _ in PIN_ROBOTS if r in pin]:
            p = pin[robot]
            for label, ours_key, pk in [("RNEA", "inverse_dynamics", "rnea"),
                                        ("mass matrix", "mass_matrix", "crba"),
                                        ("gravity", "gravity_torque", "gravity"),
                                        ("camera pose + Jacobian", "camera_pose_jacobian",
                                         "camera_pose_jacobian"),
                                        ("forward dynamics (ABA)", "forward_dynamics", "aba")]:
                o = rb.get(f"{robot}::{ours_key}")
                py = p.get("python", {}).get(pk)
                ratio = o / p[pk] if o else None
                if ratio and pk != "aba":
                    worst = max(worst, ratio)
                L.append(f"| {robot} | {label} | {fmt_ns(o)} | {fmt_ns(p[pk])}"
                         + (f" [{fmt_ns(py)}]" if py else "") + " | "
                         + (f"{ratio:.2f}" if ratio else "–") + " |")
        L.append("")
        targets.append(("RNEA, mass matrix, gravity, camera Jacobian ≤ Pinocchio C++",
                        f"worst ours / Pinocchio {worst:.2f}", 0 < worst <= 1.0))

    # --- ticks
    ct = rust.get("controller", {})
    if ct:
        L.append("### Controller tick per feature")
        L.append("")
        L.append("`cargo bench -p vs-tests --bench controller -- tick_per_feature`: one "
                 "`Controller::tick` (kinematics, J_c, g(q), Â_c, ∂ẑ/∂ξ, ẑ, Y_c, adaptation "
                 "step) one simulated second into each feature's scenario, the robot's "
                 "generated dynamics attached as `vs sim` does.")
        L.append("")
        L.append("| robot + feature | tick |")
        L.append("|---|---:|")
        for k, v in sorted(ct.items()):
            if k.startswith("tick_per_feature::"):
                L.append(f"| {k.split('::')[1].replace('_', ' + ', 1)} | {fmt_ns(v)} |")
        L.append("")
        a = ct.get("tick_per_feature::arm3_angle")
        u = ct.get("tick_per_feature::ur5_points3")
        targets.append(("tick arm3 + angle ≤ 300 ns", fmt_ns(a), bool(a and a <= 300)))
        targets.append(("tick ur5 + three points ≤ 1 µs", fmt_ns(u), bool(u and u <= 1000)))

        L.append("### Tick vs number of stored images")
        L.append("")
        L.append("`stored_images::accumulated` is `Controller::tick` (history term "
                 "`P θ̂ + r` accumulated when an image is stored, implicit step); "
                 "`plain_sum` is the same command with `Σ_j W_jᵀ K3 (W_j θ̂ + ζ_j)` summed "
                 "every tick (and the cheaper explicit step), O(l·m·dim θ).")
        L.append("")
        L.append("![tick vs stored images](@IMG@tick_vs_images.png)")
        L.append("")
        L.append("| robot + feature | form | 1 | 10 | 100 | 1000 |")
        L.append("|---|---|---:|---:|---:|---:|")
        flat = True
        for case in ["arm3_angle", "ur5_points3"]:
            for form in ["accumulated", "plain_sum"]:
                vals = [ct.get(f"stored_images::{form}::{case}::{n}") for n in (1, 10, 100, 1000)]
                L.append(f"| {case.replace('_', ' + ', 1)} | {form} | "
                         + " | ".join(fmt_ns(v) for v in vals) + " |")
                if form == "accumulated" and all(vals):
                    flat = flat and max(vals) <= 1.3 * min(vals)
        L.append("")
        targets.append(("tick flat in stored images (accumulated form)",
                        "max/min over 1…1000 images ≤ 1.3" if flat else "not flat", flat))
        plot(ct)

    sim = rust.get("sim", {})
    if sim:
        L.append("### Simulation speed (1 ms RK4, simulated seconds per wall second)")
        L.append("")
        L.append("`cargo bench -p vs-tests --bench tick -- sim`: one simulated second from "
                 "the scenario's start.")
        L.append("")
        L.append("| run | wall time per simulated s | × real time |")
        L.append("|---|---:|---:|")
        best = {}
        for k, v in sorted(sim.items()):
            group, _, run_name = k.partition("::")
            if not group.startswith("sim"):
                continue
            x = 1e9 / v
            label = run_name if group == "sim" else f"{run_name} ({group})"
            L.append(f"| {label} | {fmt_ns(v)} | {x:.0f} |")
            robot = run_name.split("_")[0]
            if group == "sim" and x > best.get(robot, (0, ""))[0]:
                best[robot] = (x, run_name)
        L.append("")
        L.append("(`sim::*` is the simulator as scenarios build it; other groups are "
                 "variants defined in `tests/benches/tick.rs`.)")
        L.append("")
        for robot, goal in [("arm3", 3000), ("ur5", 1000)]:
            x, run_name = best.get(robot, (None, ""))
            targets.append((f"simulation ≥ {goal}× real time, {robot}, 1 ms RK4",
                            f"{x:.0f}× ({run_name})" if x else "–", bool(x and x >= goal),
                            "the forward dynamics, four calls per RK4 step, is most of the "
                            "cost of a step"))

    mv = load("mujoco_vs_plant")
    if mv:
        b = mv["ns_per_step"]
        L.append("### Simulation step vs MuJoCo")
        L.append("")
        L.append(f"MuJoCo {mv['mujoco']} (`bench/peers/mujoco_bench.py`: its C rollout loop, "
                 "RK4 at 1 ms, contacts and constraints off, the scenario's armature, "
                 "damping and friction zeroed, passive from q0) against our plant step "
                 "(`cargo bench -p vs-tests --bench tick -- plant`: `vs_sim::sim::rk4_step` "
                 "on the generated forward dynamics, the same start), interleaved "
                 f"{mv['rounds']} times, best of each; MuJoCo with fixed links fused "
                 "(`fusestatic`, its fastest form of the model) and as imported. The last "
                 "columns are our whole simulation step (`sim::*`: controller, camera and log "
                 "included; MuJoCo's step has none of them), from the `rust` step's run.")
        L.append("")
        L.append("| robot | MuJoCo, fused | MuJoCo, as imported | ours, plant | "
                 "MuJoCo (fused) / ours | ours, whole step | MuJoCo (fused) / whole step |")
        L.append("|---|---:|---:|---:|---:|---:|---:|")
        worst = None
        for robot, sim_bench in MUJOCO_ROBOTS:
            mf, mu, us = (b.get(f"mujoco_fused::{robot}"), b.get(f"mujoco_unfused::{robot}"),
                          b.get(f"ours::{robot}"))
            whole = sim[sim_bench] / 1000 if sim_bench in sim else None
            r = mf / us if mf and us else None
            if r is not None and (worst is None or r < worst[0]):
                worst = (r, robot)
            rw = f"{mf / whole:.1f}×" if mf and whole else "–"
            L.append(f"| {robot} | {fmt_ns(mf)} | {fmt_ns(mu)} | {fmt_ns(us)} | "
                     f"{r:.1f}× | {fmt_ns(whole)} | {rw} |" if r else f"| {robot} | – |")
        L.append("")
        if worst:
            targets.append(("plant step ≥ 10× faster than MuJoCo's RK4, every reference robot",
                            f"worst {worst[0]:.1f}× ({worst[1]})", worst[0] >= 10.0,
                            "the forward dynamics, four calls per RK4 step, is the step"))

    gen = rust.get("generate", {})
    gf = rust.get("generated", {})
    if gen or gf:
        L.append("### Generation time and generated functions")
        L.append("")
        L.append("`cargo bench -p vs-derive --bench generate` (parse, expand, derive, "
                 "simplify, emit, format) and `cargo bench -p vs-tests --bench generated` "
                 "(ns per call).")
        L.append("")
        L.append("| feature | generation | observe | a_c | dz_dxi | y_c | w_zeta |")
        L.append("|---|---:|---:|---:|---:|---:|---:|")
        for f in FEATURES:
            L.append(f"| {f} | {fmt_ns(gen.get(f'feature::{f}'))} | "
                     + " | ".join(fmt_ns(gf.get(f"{f}::{fn}"))
                                  for fn in ["observe"] + FUNCS) + " |")
        L.append(f"| all nine, one after the other (`all_builtins`) | "
                 f"{fmt_ns(gen.get('all_builtins'))} | | | | | |")
        g1 = rust.get("generate_1thread", {})
        L.append(f"| **all nine, as the build script** (`builder_all`, {os.cpu_count()} threads) | "
                 f"**{fmt_ns(gen.get('builder_all'))}** | | | | | |")
        L.append(f"| all nine, as the build script, one thread (CPU time) | "
                 f"{fmt_ns(g1.get('builder_all'))} | | | | | |")
        L.append("")
        ba = gen.get("builder_all")
        if ba is not None:
            targets.append(("generation of the nine built-ins ≤ 100 ms (release, as the build "
                            "script runs it)",
                            f"{fmt_ns(ba)} ({os.cpu_count()} threads), "
                            f"{fmt_ns(g1.get('builder_all'))} on one thread",
                            ba <= 100e6,
                            "see the generation notes in the README"))

    T = ["### Targets", "", "| target | measured | | why missed |", "|---|---|---|---|"]
    for name, val, ok, *why in targets:
        T.append(f"| {name} | {val} | {verdict(ok)} | {'' if ok or not why else why[0]} |")
    T.append("")
    text = "\n".join(L[:2] + T + L[2:])
    (HERE / "results.md").write_text("# Benchmarks and peers: latest results\n\n"
                                     + text.replace("@IMG@", "") + "\n")
    text = text.replace("@IMG@", "bench/peers/")
    print(text, flush=True)
    readme = ROOT / "README.md"
    r = readme.read_text()
    if BEGIN in r and END in r:
        a, b = r.index(BEGIN) + len(BEGIN), r.index(END)
        readme.write_text(r[:a] + "\n" + text + "\n" + r[b:])
        log("README.md: performance block rewritten")
    else:
        log("README.md has no peers markers; wrote bench/peers/results.md only")


def plot(ct):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [1, 10, 100, 1000]
    fig, ax = plt.subplots(figsize=(6, 4))
    for case, style in [("arm3_angle", "-"), ("ur5_points3", "--")]:
        for form, marker in [("accumulated", "o"), ("plain_sum", "s")]:
            vals = [ct.get(f"stored_images::{form}::{case}::{n}") for n in ns]
            if all(vals):
                ax.plot(ns, [v / 1e3 for v in vals], style, marker=marker,
                        label=f"{case.replace('_', ' + ', 1)}, {form.replace('_', ' ')}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("stored images")
    ax.set_ylabel("controller tick (µs)")
    ax.set_title("Tick vs number of stored images")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "tick_vs_images.png", dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", default=",".join(STEPS), help=f"comma list of {STEPS}")
    ap.add_argument("--rust", default=None,
                    help="with step rust: only these benches (" +
                    ",".join(n for n, _, _ in RUST_BENCHES) + ")")
    ap.add_argument("--sf-timeout", type=float, default=SF_TIMEOUT,
                    help=f"with step sympy_factored: seconds per feature (default {SF_TIMEOUT})")
    args = ap.parse_args()
    globals()["SF_TIMEOUT"] = args.sf_timeout
    steps = args.steps.split(",")
    for s in steps:
        if s not in STEPS:
            sys.exit(f"unknown step {s!r}; steps: {', '.join(STEPS)}")
    ensure_venv()
    WORK.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    run(["cargo", "build", "--release", "-p", "vs-cli"])
    FEATURES[:] = [f["name"] for f in json.loads(
        run([ROOT / "target/release/vs", "list", "--json"]))]
    for s in STEPS:
        if s in steps:
            log(f"== {s}")
            if s == "rust":
                step_rust(args.rust.split(",") if args.rust else None)
            elif s == "report":
                report()
            else:
                globals()[f"step_{s}"]()
    log(f"done in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
