#!/usr/bin/env python3
"""Identifiability table of the built-in features, for the README.

    python3 bench/identifiability.py            # measure and rewrite the README block
    python3 bench/identifiability.py --no-bench # ranks and op counts only (ticks: "-")

For every built-in it runs `vs inspect NAME --json --identifiability` (exact and
numerical ranks, reduced dimension, images needed) and `vs inspect NAME --json
--raw` (op counts of the raw form), and times one controller tick in both forms
with divan (`cargo bench -p vs-tests --bench reduced` for the features whose forms
differ, `--bench controller -- tick_per_feature` for the others, whose two forms
are the same code). The table replaces the block between
`<!-- identifiability:begin -->` and `<!-- identifiability:end -->` in README.md.
Standard library only.
"""
import json
import platform
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# The paper's dim θ where it states one (§V); every other built-in gets "–".
PAPER_DIM = {"distance": 15, "angle": 9, "area_paper": 60}


def features():
    """(name, paper's dim θ or None, robot) for every built-in, from the registry
    (`vs list --json`): arm3 unless the feature has more rows than its 3 joints
    (Theorem 1 needs m ≤ n), then ur5."""
    out = json.loads(run([str(ROOT / "target/release/vs"), "list", "--json"]))
    return [(f["name"], PAPER_DIM.get(f["name"]), "arm3" if f["m"] <= 3 else "ur5")
            for f in out]


# the tick functions: everything a controller tick evaluates
TICK_FUNCTIONS = ["z_hat", "a_c", "dz_dxi", "y_c"]


def run(cmd):
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return r.stdout


def vs(*args):
    return json.loads(run([str(ROOT / "target/release/vs"), *args]))


def ops(v, names):
    return sum(sum(v["ops"][f].values()) for f in names)


UNITS = {"ns": 1.0, "µs": 1e3, "us": 1e3, "ms": 1e6, "s": 1e9}


def divan_medians(out):
    """{bench path: median ns} from divan's tree output (columns fastest │ slowest │
    median │ …; the path joins the tree's names with ::)."""
    res = {}
    stack = []
    for line in out.splitlines():
        m = re.match(r"^((?:│  |   )*)(?:[├╰]─ )?(\S+)(.*)$", line)
        if not m:
            continue
        depth = len(m.group(1)) // 3
        stack = stack[:depth] + [m.group(2)]
        cols = [c.strip() for c in m.group(3).split("│")]
        if len(cols) < 3:
            continue
        t = cols[2].split()
        if len(t) == 2 and t[1] in UNITS:
            res["::".join(stack)] = float(t[0]) * UNITS[t[1]]
    return res


def fmt_ns(x):
    if x is None:
        return "-"
    return f"{x:.0f} ns" if x < 1e4 else f"{x / 1e3:.1f} µs"


def main():
    bench = "--no-bench" not in sys.argv
    run(["cargo", "build", "--release", "-q", "-p", "vs-cli"])
    ticks = {}
    if bench:
        out = run(["cargo", "bench", "-q", "-p", "vs-tests", "--bench", "reduced"])
        for k, v in divan_medians(out).items():
            form, _, feat = k.partition("::")
            ticks[(form, feat)] = v
        out = run(["cargo", "bench", "-q", "-p", "vs-tests", "--bench", "controller", "--", "tick_per_feature"])
        for k, v in divan_medians(out).items():
            name = k.split("::")[-1]
            feat = name.split("_", 1)[1] if "_" in name else name
            ticks.setdefault(("same", feat), v)
    rows = []
    for name, paper, robot in features():
        v = vs("inspect", name, "--json", "--identifiability", "--images", "200")
        raw = vs("inspect", name, "--json", "--raw")
        i = v["identifiability"]
        same = v["generated_dim"] == v["theta_dim"]
        t_red = ticks.get(("same", name)) if same else ticks.get(("reduced", name))
        t_raw = ticks.get(("same", name)) if same else ticks.get(("raw", name))
        rows.append(
            f"| {name} | {paper or '–'} | {v['theta_dim']} | {i['structural_rank_exact']} / "
            f"{i['structural_rank_manifold']} | {v['generic_rank']}{' (scale)' if v['scale_ambiguity'] else ''} | "
            f"{v['reduced_dim']} | {v['images_needed']} | {ops(raw, TICK_FUNCTIONS)} → {ops(v, TICK_FUNCTIONS)} | "
            f"{fmt_ns(t_raw)} → {fmt_ns(t_red)} ({robot}) |"
        )
    head = (
        "| feature | paper dim θ | raw dim θ | structural rank exact / on rotations | generic rank | "
        "reduced dim | images needed | tick-function ops raw → reduced | tick raw → reduced |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    machine = f"{platform.machine()}, {run(['nproc']).strip()} cores, {platform.system()}"
    block = (
        "<!-- identifiability:begin -->\n"
        f"{head}\n" + "\n".join(rows) + "\n\n"
        f"_Written by `python3 bench/identifiability.py` on {machine}; ranks at 1e-9 relative "
        f"over 200 random views; ops = {' + '.join(TICK_FUNCTIONS)} (adds, muls, divs, sqrt; "
        "negations free); ticks: divan medians, release._\n"
        "<!-- identifiability:end -->"
    )
    print(block)
    readme = ROOT / "README.md"
    text = readme.read_text()
    pat = re.compile(r"<!-- identifiability:begin -->.*?<!-- identifiability:end -->", re.S)
    if not pat.search(text):
        sys.exit("README.md has no identifiability block (add the two markers)")
    readme.write_text(pat.sub(lambda _: block, text))


if __name__ == "__main__":
    main()
