#!/usr/bin/env python3
"""Compare vs-derive's operation counts with sympy's common-subexpression
elimination on the same polynomials.

Input: a JSON file, a list with one entry per generated function. An entry is
either a plain list of outputs, or an object

    {"name": "centroid::a_c", "ops": 642,
     "ops_detail": {"add": 300, "mul": 342, "div": 0, "sqrt": 0},
     "outputs": [...]}

where "ops" (ours, optional) is compared against. Each output is a list of
terms [coef_num, coef_den, [[var, exp], ...]] (what `vs_derive::simplify::
to_json` writes for one function and `function_json` wraps with a name and
the op count). Variables are integers; they become sympy symbols v<index>.

Counting rules (the same as `Ops` in vs-derive/src/expr.rs):
  * an n-ary sum of k operands: k - 1 additions; a subtraction is an addition;
  * an n-ary product of k factors: k - 1 multiplications; a numeric factor
    +-1 is free, any other numeric factor costs one multiplication;
  * negation is free;
  * a power x**e (integer e >= 1) costs e - 1 multiplications (repeated
    multiplication; vs-derive writes x**4 as (x*x)*(x*x), 2 multiplications,
    so this rule is slightly in sympy's disfavour for e >= 4; such powers are
    rare here) -- use --pow-chain to count the addition-chain length instead;
  * each cse replacement is computed once; its symbol is free where used.

Usage:
    python3 bench/sympy_compare.py dump.json [--only REGEX] [--max-terms N]
                                   [--optimizations basic] [--pow-chain]

sympy is taken from PyPI: if `import sympy` fails, the script runs
`python3 -m pip install --user sympy` once (disable with --no-install).
"""
import argparse
import json
import re
import subprocess
import sys
import time


def ensure_sympy(install):
    try:
        import sympy  # noqa: F401
    except ImportError:
        if not install:
            sys.exit("sympy is missing: pip install sympy (or drop --no-install)")
        print("sympy not found; installing it from PyPI ...", file=sys.stderr)
        subprocess.check_call([sys.executable, "-m", "pip", "install", "--user", "sympy"])
        import importlib
        import site

        importlib.invalidate_caches()
        sys.path.append(site.getusersitepackages())
    import sympy

    return sympy


def pow_cost(e, chain):
    """Multiplications for x**e, e >= 1."""
    if not chain:
        return e - 1

    # vs-derive's split: x^e = x^(e//2) * x^(e - e//2), equal halves shared
    def split(n):
        if n == 1:
            return 0
        if n % 2 == 0:
            return split(n // 2) + 1
        return split(n // 2) + split(n - n // 2) + 1

    return split(e)


class Counter:
    """Operation counts of sympy expressions (trees; cse symbols are leaves)."""

    def __init__(self, chain):
        self.chain = chain
        self.add = 0
        self.mul = 0
        self.div = 0
        self.other = 0

    def count(self, e):
        if e.is_Atom:
            return
        if e.is_Add:
            self.add += len(e.args) - 1
            for a in e.args:
                self.count(a)
            return
        if e.is_Mul:
            coeff, factors = e.as_coeff_mul()
            n = 0
            for f in factors:
                if f.is_Pow and f.exp.is_Integer and f.exp > 0:
                    self.mul += pow_cost(int(f.exp), self.chain)
                    self.count(f.base)
                    n += 1
                elif f.is_Pow and f.exp.is_Integer and f.exp < 0:
                    # a / b**k: one division, k - 1 multiplications
                    self.div += 1
                    self.mul += pow_cost(int(-f.exp), self.chain)
                    self.count(f.base)
                    n += 1
                else:
                    self.count(f)
                    n += 1
            if n == 0:
                return
            self.mul += n - 1
            if coeff != 1 and coeff != -1:
                # a numeric factor (also 1/q: vs-derive multiplies by the literal)
                self.mul += 1
            return
        if e.is_Pow:
            if e.exp.is_Integer and e.exp > 0:
                self.mul += pow_cost(int(e.exp), self.chain)
            elif e.exp.is_Integer and e.exp < 0:
                self.div += 1
                self.mul += pow_cost(int(-e.exp), self.chain)
            else:
                self.other += 1
            self.count(e.base)
            return
        # anything else (functions): one op, plus its arguments
        self.other += 1
        for a in e.args:
            self.count(a)

    def total(self):
        return self.add + self.mul + self.div + self.other


def build(sympy, outputs, symbols):
    exprs = []
    for terms in outputs:
        acc = []
        for num, den, mono in terms:
            factors = []
            for v, e in mono:
                if v not in symbols:
                    symbols[v] = sympy.Symbol(f"v{v}")
                factors.append(symbols[v] ** e)
            acc.append(sympy.Rational(num, den) * sympy.Mul(*factors))
        exprs.append(sympy.Add(*acc))
    return exprs


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("json", help="dump of polynomials (see the module docs)")
    ap.add_argument("--only", help="regex on function names")
    ap.add_argument("--max-terms", type=int, default=None, help="skip larger functions")
    ap.add_argument("--optimizations", default=None, help="passed to sympy.cse (e.g. basic)")
    ap.add_argument("--pow-chain", action="store_true", help="count x**e as vs-derive builds it")
    ap.add_argument("--no-install", action="store_true", help="never pip install sympy")
    args = ap.parse_args()
    sympy = ensure_sympy(not args.no_install)

    with open(args.json) as f:
        data = json.load(f)
    if isinstance(data, dict):
        data = [data]

    rows = []
    print(
        f"{'function':<28} {'outs':>5} {'terms':>7} | {'ours':>7} "
        f"{'cse':>7} {'cse add':>7} {'cse mul':>7} {'ratio':>6} {'time':>7}"
    )
    for k, entry in enumerate(data):
        if isinstance(entry, list):
            entry = {"name": f"function_{k}", "outputs": entry}
        name = entry.get("name", f"function_{k}")
        if args.only and not re.search(args.only, name):
            continue
        outputs = entry["outputs"]
        terms = sum(len(o) for o in outputs)
        if args.max_terms is not None and terms > args.max_terms:
            print(f"{name:<28} {len(outputs):>5} {terms:>7} | skipped (--max-terms)")
            continue
        ours = entry.get("ops")
        t0 = time.time()
        exprs = build(sympy, outputs, {})
        kw = {}
        if args.optimizations:
            kw["optimizations"] = args.optimizations
        repl, reduced = sympy.cse(exprs, **kw)
        dt = time.time() - t0
        c = Counter(args.pow_chain)
        for _, e in repl:
            c.count(e)
        for e in reduced:
            c.count(e)
        total = c.total()
        ratio = f"{ours / total:.2f}" if ours is not None and total else "-"
        ours_s = str(ours) if ours is not None else "-"
        print(
            f"{name:<28} {len(outputs):>5} {terms:>7} | {ours_s:>7} "
            f"{total:>7} {c.add:>7} {c.mul:>7} {ratio:>6} {dt:>6.2f}s",
            flush=True,
        )
        rows.append((ours, total))
    have = [(o, t) for o, t in rows if o is not None]
    if have:
        so = sum(o for o, _ in have)
        st = sum(t for _, t in have)
        print(f"{'TOTAL':<28} {'':>5} {'':>7} | {so:>7} {st:>7} {'':>7} {'':>7} {so / st:>6.2f}")


if __name__ == "__main__":
    main()
