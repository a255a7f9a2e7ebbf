"""Op counts of the generated functions: ours, sympy `cse`, SymForce; and SymForce's C++.

Input: the dump of `measure_builtins` (bench/README.md): per generated function its
expanded polynomials (our variables `v<index>`) and our op count. The variable layout
of a feature (vs-derive/src/symbols.rs) follows from its sizes (`vs inspect --json`):

    λ (nl) | R 9 (row-major) | c 3 | t 3 | K 9 | K⁻¹ 9 | s (ns) | y m | Δy m | b m | ξ 6 | θ

Every count uses one rule (the `Counter` of bench/sympy_compare.py, which is `Ops` of
vs-derive/src/expr.rs): an n-ary sum is n − 1 adds (a subtraction is an add), an n-ary
product n − 1 muls, a numeric factor other than ±1 one mul, negation free, `x**e` the
multiplications of vs-derive's addition chain (`x⁴ = x²·x²`: 2), a division one div, a
square root one sqrt, and each common subexpression once. SymForce also reports its own
count (sympy's `count_ops` of its output: negations and each power count there); both are
kept, the table uses ours.
"""

import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from sympy_compare import Counter, build  # noqa: E402

# The generated functions compared, with the inputs of their Rust signature in order.
FUNCS = {
    "a_c": ["r", "c", "k", "s", "y", "theta"],
    "dz_dxi": ["r", "c", "k", "s", "theta"],
    "y_c": ["r", "c", "k", "s", "y", "dy", "b"],
    "w_zeta": ["r", "c", "k", "s", "y"],
}


class Layout:
    """vs-derive's variable numbering for one feature (symbols.rs)."""

    def __init__(self, nl, ns, m, p):
        self.nl, self.ns, self.m, self.p = nl, ns, m, p
        self.base_s = nl + 33
        self.base_y = self.base_s + ns
        self.base_theta = self.base_y + 3 * m + 6

    def block(self, v):
        """(input name, flat index) of variable v."""
        if v < self.nl:
            raise ValueError(f"λ variable v{v} in a generated function")
        r = v - self.nl
        if r < 9:
            return "r", r
        if r < 12:
            return "c", r - 9
        if r < 15:
            raise ValueError("t in a generated function")
        if r < 24:
            return "k", r - 15
        if r < 33:
            return "ki", r - 24
        if v < self.base_y:
            return "s", v - self.base_s
        r = v - self.base_y
        m = self.m
        for i, name in enumerate(["y", "dy", "b"]):
            if r < (i + 1) * m:
                return name, r - i * m
        if r < 3 * m + 6:
            raise ValueError("ξ in a generated function")
        return "theta", v - self.base_theta

    def size(self, name):
        return {"r": 9, "c": 3, "k": 9, "ki": 9, "s": self.ns, "y": self.m,
                "dy": self.m, "b": self.m, "theta": self.p}[name]


def count(exprs_and_temps):
    c = Counter(chain=True)
    for e in exprs_and_temps:
        c.count(e)
    return c


def sympy_cse(sympy, entry):
    """sympy.cse over all outputs of one function together; our counting rule."""
    t0 = time.time()
    exprs = build(sympy, entry["outputs"], {})
    repl, reduced = sympy.cse(exprs)
    c = count([e for _, e in repl] + list(reduced))
    return {"total": c.total(), "add": c.add, "mul": c.mul, "div": c.div,
            "other": c.other, "seconds": time.time() - t0}


def symforce_function(sympy, entry, feature, func, lay, outdir):
    """Generates the function with SymForce's C++ codegen into outdir; returns its op
    counts (SymForce's own and ours on its cse output) and the C++ wrapper source."""
    import symforce.symbolic as sf
    from symforce import codegen
    from symforce.codegen import codegen_util
    from symforce.values import Values

    t0 = time.time()
    used = {}
    for terms in entry["outputs"]:
        for _, _, mono in terms:
            for v, _ in mono:
                used[v] = lay.block(v)
    args = [a for a in FUNCS[func] if lay.size(a) > 0]
    if any(b == "ki" for b, _ in used.values()):
        args.append("ki")
    mats = {a: sf.Matrix(lay.size(a), 1, [sf.Symbol(f"{a}_{i}") for i in range(lay.size(a))])
            for a in args}
    symbol = {v: mats[b][i] for v, (b, i) in used.items()}
    outs = []
    for terms in entry["outputs"]:
        acc = sf.S(0)
        for num, den, mono in terms:
            t = sf.Rational(num, den)
            for v, e in mono:
                t = t * symbol[v] ** e
            acc = acc + t
        outs.append(acc)
    inputs = Values()
    for a in args:
        inputs[a] = mats[a]
    outputs = Values()
    outputs["out"] = sf.Matrix(len(outs), 1, outs)
    name = f"sf_{feature}_{func}"

    # keep SymForce's own cse result to count it with our rule as well
    captured = {}
    orig = codegen_util.perform_cse

    def capture(*a, **kw):
        res = orig(*a, **kw)
        captured["res"] = res
        return res

    codegen_util.perform_cse = capture
    try:
        cg = codegen.Codegen(inputs=inputs, outputs=outputs, config=codegen.CppConfig(),
                             name=name, return_key="out")
        gen = cg.generate_function(output_dir=outdir, skip_directory_nesting=True)
    finally:
        codegen_util.perform_cse = orig
    temps, simplified = captured["res"]
    flat = [sympy.S(e) for _, e in temps]
    for group in simplified.dense + simplified.sparse:
        flat.extend(sympy.S(e) for e in group)
    c = count(flat)
    header = Path(gen.generated_files[0])
    text = header.read_text()
    m = re.search(r"^Eigen::Matrix<Scalar, (\d+), 1> (\w+)\(", text, re.M)
    reported = int(re.search(r"// Total ops: (\d+)", text).group(1))
    assert m and int(m.group(1)) == len(outs), f"{name}: unexpected signature"
    cpp_name = m.group(2)
    # extern "C" wrapper with the Rust signature: row-major arrays, flat output
    params = ", ".join(f"const double* {a}" for a in FUNCS[func]) + ", double* out"
    body = []
    call = []
    for a in args:
        if a == "ki":
            # K⁻¹ of the upper-triangular K, as the generated Rust computes it (inv_k)
            body.append(
                "  const double ia = 1.0 / k[0], id = 1.0 / k[4], ib = -k[1] * ia * id;\n"
                "  const double ki[9] = {ia, ib, -(k[2] * ia + k[5] * ib), 0.0, id,"
                " -k[5] * id, 0.0, 0.0, 1.0};")
        call.append(f"Eigen::Map<const Eigen::Matrix<double, {lay.size(a)}, 1>>({a})")
    wrapper = (
        f'#include "{header.name}"\n'
        f'extern "C" void {name}({params}) {{\n'
        + "".join(b + "\n" for b in body)
        + f"  Eigen::Map<Eigen::Matrix<double, {len(outs)}, 1>> o(out);\n"
        + f"  o = sym::{cpp_name}<double>({', '.join(call)});\n}}\n"
    )
    return {
        "reported": reported,
        "total": c.total(), "add": c.add, "mul": c.mul, "div": c.div, "other": c.other,
        "outputs": len(outs),
        "seconds": time.time() - t0,
    }, wrapper
