"""The fairer sympy peer: each built-in feature written in sympy from the factorization
of its `.vs` file, differentiated by sympy, then `cse` over all outputs of a function.

The other sympy column of `run.py` hands sympy our *expanded* polynomials. A sympy user
would rather write the feature as the `.vs` file does (angle: `p = aᵀb`,
`a = (Rᵀu1)[0:2]`, `z = (ν1ᵀa)(ν2ᵀb)`) and let sympy do the rest. This module does that,
by hand-transcribing every file of `features/` (same symbols as vs-derive: `r_ij`,
`c_i = (Rᵀt)_i`, K upper triangular with K[2] = [0, 0, 1], K⁻¹ with the same pattern,
the measured signals `s_i`, `y_i`, `dy_i`, `b_i`, `θ_k`), and derives the quantities
the generated functions return, without ever calling `expand`:

- θ: the λ-monomials in **our** order and form (read from `vs inspect NAME --json
  --raw`); the coefficient of a monomial λ^α in p_i is the Taylor coefficient
  `∂^α p_i / α!` at λ = 0 (sympy `diff` of the factored expression, then λ = 0), so
  `ξ_ik`, `η_ik`, `ς_i`, `γ_i` stay in whatever form sympy's differentiation produces;
- twist partials by the chain rule through R and c, `Ṙ = R[ω]×`, `ċ = v + c × ω`
  (linear part of the twist first);
- `z_hat` = η θ̂ + γ; `a_c` = ∂p̂/∂ξ − y ∂ẑ/∂ξ (θ̂ for the monomials); `dz_dxi` =
  ∂ẑ/∂ξ; `y_c[j][k] = −Σ_i A_c^(k)[i][j] b_i dy_i − ½ Σ_i dy_i b_i dy_i ∂η_ik/∂ξ_j`;
  `w_zeta` = W (m × dim θ, `W_ik = y_i η_ik − ξ_ik`) then ζ (`ζ_i = y_i γ_i − ς_i`).

Two forms: `raw` (θ = the raw monomials, what a sympy user gets by collecting
monomials; compared with `vs gen --raw`) and `reduced` (θ_b, the base parameters of our
identifiability analysis: the pivot columns of ξ and η, compared with the default
generated code; only for the features where the two differ).

`sympy.cse` runs twice per function: as called by default (the count in the table, as for
the expanded peer) and with `optimizations="basic"` (kept under "basic" as a sensitivity:
sometimes smaller, sometimes larger). Before anything is counted, every output is evaluated (the cse result itself, i.e. the
counted code) at random points, R a random rotation and the measured signals measured
from a random geometry, and compared with our expanded polynomials from the dump of
`measure_builtins` (reduced form; the raw outputs through G: A_c(θ) = A_c,b(Gθ),
Y_c = Y_c,b G, W = W_b G), to 1e-9 of the largest output of the function. A mismatch
raises `Mismatch`.

Command line (what run.py's step `sympy_factored` calls, one process per feature so
that a timeout can stop it):

    python sympy_factored.py FEATURE --dump target/peers/builtins.json \
        --raw-inspect raw.json --inspect reduced.json --out result.json
"""

import argparse
import json
import math
import random
import re
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import sympy as sp  # noqa: E402

FUNCS = ["z_hat", "a_c", "dz_dxi", "y_c", "w_zeta"]
# sympy.cse as called: the default (counted in the table, like the expanded peer) and
# with optimizations="basic" (kept in the results as a sensitivity)
CSE_VARIANTS = [("default", {}), ("basic", {"optimizations": "basic"})]
COMPONENTS = {"point": ["x", "y", "z"], "direction": ["x", "y", "z"],
              "line": ["ux", "uy", "uz", "mx", "my", "mz"]}


class Mismatch(Exception):
    pass


# ---------------------------------------------------------------- the known quantities

R = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"r{i}{j}"))
C = sp.Matrix(3, 1, lambda i, _: sp.Symbol(f"c{i}"))


def _upper(name):
    s = {(i, j): sp.Symbol(f"{name}{i}{j}") for i in range(2) for j in range(i, 3)}
    return sp.Matrix([[s[0, 0], s[0, 1], s[0, 2]], [0, s[1, 1], s[1, 2]], [0, 0, 1]])


K = _upper("k")
KI = _upper("ki")


def cam_point(x):
    return R.T * x - C


def cam_dir(u):
    return R.T * u


def cam_line(l):
    uc = R.T * l[0:3, 0]
    mc = R.T * l[3:6, 0] - C.cross(uc)
    return uc, mc


def proj(v):
    return (K * v)[0:2, 0]


# ---------------------------------------------------------------- the nine features
# Each returns (rows [(p_i, z_i)], measured symbol count); λ is the list of the
# parameters' column vectors in declaration order, s the measured symbols.


def f_point(lam, s):
    c = cam_point(lam[0])
    q = proj(c)
    return [(q[0], c[2]), (q[1], c[2])]


def f_line(lam, s):
    _, mc = cam_line(lam[0])
    h = KI.T * mc
    return [(h[0], h[2]), (h[1], h[2])]


def f_distance(lam, s):
    d = sp.Matrix(s[0:2])
    c1, c2 = cam_point(lam[0]), cam_point(lam[1])
    return [(d.dot(proj(c2[2] * c1 - c1[2] * c2)), c1[2] * c2[2])]


def _angle(a, b, s):
    nu1, nu2 = sp.Matrix(s[0:2]), sp.Matrix(s[2:4])
    return [(a.dot(b), nu1.dot(a) * nu2.dot(b))]


def f_angle(lam, s):
    return _angle(cam_dir(lam[0])[0:2, 0], cam_dir(lam[1])[0:2, 0], s)


def f_angle_persp(lam, s):
    a = (KI.T * cam_line(lam[0])[1])[0:2, 0]
    b = (KI.T * cam_line(lam[1])[1])[0:2, 0]
    return _angle(a, b, s)


def f_centroid(lam, s):
    c1, c2, c3 = (cam_point(x) for x in lam)
    p = proj(c1) * c2[2] * c3[2] + proj(c2) * c1[2] * c3[2] + proj(c3) * c1[2] * c2[2]
    z = c1[2] * c2[2] * c3[2]
    return [(p[0] / 3, z), (p[1] / 3, z)]


def f_area_paper(lam, s):
    c1, c2, c3 = (cam_point(x) for x in lam)
    beta = c1[2] * proj(c2) - c2[2] * proj(c1)
    alpha = c1[2] * proj(c3) - c3[2] * proj(c1)
    return [(beta[0] * alpha[1] - beta[1] * alpha[0], 2 * c1[2] * c1[2] * c2[2] * c3[2])]


def f_area_det(lam, s):
    c1, c2, c3 = (cam_point(x) for x in lam)
    return [(K.det() * c1.dot(c2.cross(c3)), 2 * c1[2] * c2[2] * c3[2])]


def f_points3(lam, s):
    rows = []
    for x in lam:
        c = cam_point(x)
        q = proj(c)
        rows += [(q[0], c[2]), (q[1], c[2])]
    return rows


FEATURES = {"point": f_point, "line": f_line, "distance": f_distance, "angle": f_angle,
            "angle_persp": f_angle_persp, "centroid": f_centroid,
            "area_paper": f_area_paper, "area_det": f_area_det, "points3": f_points3}


# ---------------------------------------------------------------- measured signals (numeric)

def _normalize(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def measured_values(name, lam, Rn, cn, Kn, KIn):
    """The measured signals of the .vs files, from the geometry λ (lists)."""
    def rt(v):
        return [sum(Rn[k][i] * v[k] for k in range(3)) for i in range(3)]

    def image(x):
        xc = [a - b for a, b in zip(rt(x), cn)]
        return [sum(Kn[r][k] * xc[k] for k in range(3)) / xc[2] for r in range(2)]

    def image_line(l):
        uc = rt(l[0:3])
        mr = rt(l[3:6])
        cxu = [cn[1] * uc[2] - cn[2] * uc[1], cn[2] * uc[0] - cn[0] * uc[2],
               cn[0] * uc[1] - cn[1] * uc[0]]
        mc = [a - b for a, b in zip(mr, cxu)]
        return [sum(KIn[k][i] * mc[k] for k in range(3)) for i in range(3)]

    if name == "distance":
        w1, w2 = image(lam[0]), image(lam[1])
        return _normalize([a - b for a, b in zip(w1, w2)])
    if name == "angle":
        return _normalize(rt(lam[0])[0:2]) + _normalize(rt(lam[1])[0:2])
    if name == "angle_persp":
        return _normalize(image_line(lam[0])[0:2]) + _normalize(image_line(lam[1])[0:2])
    return []


# ---------------------------------------------------------------- θ from our names

def parse_lambda_names(params):
    names = []
    for p in params:
        names += [f"{p['name']}.{c}" for c in COMPONENTS[p["kind"]]]
    return names


def parse_monomial(text, index):
    exps = [0] * len(index)
    for f in text.split("*"):
        base, _, e = f.partition("^")
        exps[index[base]] += int(e) if e else 1
    return tuple(exps)


def parse_combination(text, index):
    """'x1.x*x2.y - 2*x1.y*x2.x' -> [(Fraction-like sympy Rational, exponents)]."""
    out = []
    parts = re.split(r" ([+-]) ", text.strip())
    signs = ["+"] + parts[1::2]
    for sign, term in zip(signs, parts[0::2]):
        coef = sp.Integer(1)
        if term.startswith("-"):
            coef, term = -coef, term[1:]
        if sign == "-":
            coef = -coef
        head, _, rest = term.partition("*")
        if re.fullmatch(r"\d+(/\d+)?", head):
            coef *= sp.Rational(head)
            term = rest
        out.append((coef, parse_monomial(term, index)))
    return out


# ---------------------------------------------------------------- derivation

def twist_rates():
    """rate[v][j]: coefficient of twist component j in the time derivative of the
    known quantity v (Ṙ = R[ω]×, ċ = v + c × ω, linear part first)."""
    def levi(i, j, k):
        return {(0, 1, 2): 1, (1, 2, 0): 1, (2, 0, 1): 1,
                (0, 2, 1): -1, (2, 1, 0): -1, (1, 0, 2): -1}.get((i, j, k), 0)

    rate = {}
    for i in range(3):
        for l in range(3):
            rate[R[i, l]] = [sp.Integer(0)] * 3 + [
                sp.Add(*[-levi(k, m, l) * R[i, m] for m in range(3)]) for k in range(3)]
    for i in range(3):
        rate[C[i]] = [sp.Integer(1 if i == j else 0) for j in range(3)] + [
            sp.Add(*[levi(i, a, k) * C[a] for a in range(3)]) for k in range(3)]
    return rate


RATE = twist_rates()


def twist_partials(e):
    """[∂e/∂ξ_j for j in 0..6] by the chain rule through R and c."""
    out = [sp.Integer(0)] * 6
    free = e.free_symbols
    for v, rates in RATE.items():
        if v not in free:
            continue
        d = sp.diff(e, v)
        for j in range(6):
            if rates[j] != 0:
                out[j] = out[j] + d * rates[j]
    return out


def taylor_coefficients(expr, lam_syms, monos):
    """{exponents: ∂^α expr / α! at λ = 0} for the wanted monomials, and the λ-free
    part; derivatives shared through a cache keyed by the sorted multiset."""
    zero = {v: 0 for v in lam_syms}
    cache = {(): expr}

    def deriv(key):
        if key not in cache:
            cache[key] = sp.diff(deriv(key[:-1]), lam_syms[key[-1]])
        return cache[key]

    res = {}
    for alpha in monos:
        key = tuple(v for v, e in enumerate(alpha) for _ in range(e))
        fact = 1
        for e in alpha:
            fact *= math.factorial(e)
        c = deriv(key).xreplace(zero)
        res[alpha] = c / fact if fact != 1 else c
    const = expr.xreplace(zero)
    return res, const


def derive(name, inspect_raw, log=print):
    """The coefficient expressions (raw θ) of one feature."""
    params = inspect_raw["params"]
    lam_names = parse_lambda_names(params)
    index = {n: k for k, n in enumerate(lam_names)}
    lam_syms = [sp.Symbol(f"lam{k}") for k in range(len(lam_names))]
    lam_vecs, k = [], 0
    for p in params:
        n = len(COMPONENTS[p["kind"]])
        lam_vecs.append(sp.Matrix(lam_syms[k:k + n]))
        k += n
    ns = sum(m["len"] for m in inspect_raw["measured"])
    s = [sp.Symbol(f"s{i}") for i in range(ns)]
    rows = FEATURES[name](lam_vecs, s)
    m = len(rows)
    assert m == inspect_raw["m"], f"{name}: {m} rows, ours {inspect_raw['m']}"
    monos = [parse_monomial(t, index) for t in inspect_raw["theta"]]
    xi, eta, vs, gam = [], [], [], []
    for p, z in rows:
        cp, p0 = taylor_coefficients(p, lam_syms, monos)
        cz, z0 = taylor_coefficients(z, lam_syms, monos)
        xi.append([cp[a] for a in monos])
        eta.append([cz[a] for a in monos])
        vs.append(p0)
        gam.append(z0)
    return {"rows": rows, "lam_syms": lam_syms, "lam_names": lam_names, "index": index,
            "s": s, "m": m, "monos": monos, "xi": xi, "eta": eta, "varsigma": vs,
            "gamma": gam}


def functions(d, cols):
    """The generated functions' outputs (sympy expressions) over θ columns `cols`."""
    m = d["m"]
    p = len(cols)
    th = [sp.Symbol(f"theta{k}") for k in range(p)]
    y = [sp.Symbol(f"y{i}") for i in range(m)]
    dy = [sp.Symbol(f"dy{i}") for i in range(m)]
    b = [sp.Symbol(f"b{i}") for i in range(m)]
    xi = [[d["xi"][i][k] for k in cols] for i in range(m)]
    eta = [[d["eta"][i][k] for k in cols] for i in range(m)]
    dxi = [[twist_partials(e) for e in row] for row in xi]
    deta = [[twist_partials(e) for e in row] for row in eta]
    dvs = [twist_partials(e) for e in d["varsigma"]]
    dgam = [twist_partials(e) for e in d["gamma"]]
    out = {}
    out["z_hat"] = [sp.Add(*[eta[i][k] * th[k] for k in range(p)]) + d["gamma"][i]
                    for i in range(m)]
    dz = [[sp.Add(*[deta[i][k][j] * th[k] for k in range(p)]) + dgam[i][j]
           for j in range(6)] for i in range(m)]
    dp = [[sp.Add(*[dxi[i][k][j] * th[k] for k in range(p)]) + dvs[i][j]
           for j in range(6)] for i in range(m)]
    out["a_c"] = [dp[i][j] - y[i] * dz[i][j] for i in range(m) for j in range(6)]
    out["dz_dxi"] = [dz[i][j] for i in range(m) for j in range(6)]
    half = sp.Rational(1, 2)
    out["y_c"] = [sp.Add(*[-(dxi[i][k][j] - y[i] * deta[i][k][j]) * b[i] * dy[i]
                           - half * dy[i] * b[i] * dy[i] * deta[i][k][j] for i in range(m)])
                  for j in range(6) for k in range(p)]
    out["w_zeta"] = ([y[i] * eta[i][k] - xi[i][k] for i in range(m) for k in range(p)]
                     + [y[i] * d["gamma"][i] - d["varsigma"][i] for i in range(m)])
    return out, {"theta": th, "y": y, "dy": dy, "b": b}


# ---------------------------------------------------------------- counting

def count(repl, reduced):
    import opcount

    c = opcount.count([e for _, e in repl] + list(reduced))
    return {"total": c.total(), "add": c.add, "mul": c.mul, "div": c.div, "other": c.other}


def compile_cse(repl, reduced, args):
    """A Python function evaluating the cse result (the counted code) at floats."""
    from sympy.printing.pycode import PythonCodePrinter

    pr = PythonCodePrinter({"fully_qualified_modules": False})
    names = {a: f"a{k}" for k, a in enumerate(args)}
    ren = {}
    for k, (sym, _) in enumerate(repl):
        ren[sym] = sp.Symbol(f"t{k}")
    allmap = {**{a: sp.Symbol(n) for a, n in names.items()}, **ren}
    lines = ["def f(" + ", ".join(names[a] for a in args) + "):"]
    for sym, e in repl:
        lines.append(f"    {ren[sym]} = {pr.doprint(e.xreplace(allmap))}")
    lines.append("    return [" + ", ".join(pr.doprint(e.xreplace(allmap)) for e in reduced) + "]")
    ns = {"math": math}
    exec("\n".join(lines), ns)
    return ns["f"]


# ---------------------------------------------------------------- numerical check

def random_rotation(rng):
    q = [rng.gauss(0, 1) for _ in range(4)]
    n = math.sqrt(sum(x * x for x in q))
    w, x, y, z = (v / n for v in q)
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def eval_poly(terms, val):
    acc = 0.0
    for num, den, mono in terms:
        t = num / den
        for v, e in mono:
            t *= val[v] ** e
        acc += t
    return acc


def check_point(name, d, inspect_raw, rng):
    """One random point: values of every sympy input symbol and of our dump variables."""
    nl = len(d["lam_syms"])
    ns = len(d["s"])
    m = d["m"]
    Rn = random_rotation(rng)
    cn = [rng.uniform(-1, 1) for _ in range(3)]
    k00, k11 = rng.uniform(400, 900), rng.uniform(400, 900)
    k01, k02, k12 = rng.uniform(-5, 5), rng.uniform(200, 400), rng.uniform(150, 300)
    # scaled so that p and z are of comparable size (any values would do)
    Kn = [[k00 / 500, k01 / 500, k02 / 500], [0.0, k11 / 500, k12 / 500], [0.0, 0.0, 1.0]]
    ia, idd = 1 / Kn[0][0], 1 / Kn[1][1]
    ib = -Kn[0][1] * ia * idd
    KIn = [[ia, ib, -(Kn[0][2] * ia + Kn[1][2] * ib)], [0.0, idd, -Kn[1][2] * idd],
           [0.0, 0.0, 1.0]]
    # a geometry in front of the camera only matters for the measured signals
    lam_geo = []
    for p in inspect_raw["params"]:
        n = len(COMPONENTS[p["kind"]])
        lam_geo.append([rng.uniform(-1, 1) for _ in range(n)])
    sv = measured_values(name, lam_geo, Rn, cn, Kn, KIn)
    assert len(sv) == ns
    val = {}
    for i in range(3):
        for j in range(3):
            val[R[i, j]] = Rn[i][j]
        val[C[i]] = cn[i]
    for i in range(2):
        for j in range(i, 3):
            val[K[i, j]] = Kn[i][j]
            val[KI[i, j]] = KIn[i][j]
    for i, x in enumerate(sv):
        val[d["s"][i]] = x
    y = [rng.uniform(-1, 1) for _ in range(m)]
    dy = [rng.uniform(-1, 1) for _ in range(m)]
    b = [rng.uniform(0.5, 2) for _ in range(m)]
    lam = [rng.uniform(-1, 1) for _ in range(nl)]
    # our variables (symbols.rs)
    base_s = nl + 33
    base_y = base_s + ns
    base_theta = base_y + 3 * m + 6
    ours = {}
    for i in range(3):
        for j in range(3):
            ours[nl + 3 * i + j] = Rn[i][j]
            ours[nl + 15 + 3 * i + j] = Kn[i][j]
            ours[nl + 24 + 3 * i + j] = KIn[i][j]
        ours[nl + 9 + i] = cn[i]
    for i, x in enumerate(sv):
        ours[base_s + i] = x
    for i in range(m):
        ours[base_y + i] = y[i]
        ours[base_y + m + i] = dy[i]
        ours[base_y + 2 * m + i] = b[i]
    return val, ours, y, dy, b, lam, base_theta


def close(a, b, what):
    scale = max([abs(x) for x in a] + [abs(x) for x in b] + [1e-300])
    worst = max((abs(x - z) for x, z in zip(a, b)), default=0.0)
    if len(a) != len(b) or worst > 1e-9 * scale:
        raise Mismatch(f"{what}: sympy (factored) and ours differ: worst |Δ| = {worst:.3e} "
                       f"vs largest output {scale:.3e} ({len(a)} vs {len(b)} outputs)")
    return worst / scale


# ---------------------------------------------------------------- one feature

def run_feature(name, dump, inspect_raw, inspect_red, npoints=3, seed=1, log=print):
    t0 = time.time()
    d = derive(name, inspect_raw)
    log(f"{name}: θ coefficients ({len(d['monos'])} monomials) in {time.time() - t0:.1f} s")
    rng = random.Random(seed)
    nraw = len(d["monos"])

    # sanity: p = ξθ + ς, z = ηθ + γ at random λ (θ complete for our transcription)
    for _ in range(2):
        val, _, _, _, _, lam, _ = check_point(name, d, inspect_raw, rng)
        val.update({v: x for v, x in zip(d["lam_syms"], lam)})
        thv = [math.prod(x ** e for x, e in zip(lam, a)) for a in d["monos"]]
        for i, (p, z) in enumerate(d["rows"]):
            for full, co, c0 in [(p, d["xi"][i], d["varsigma"][i]),
                                 (z, d["eta"][i], d["gamma"][i])]:
                a = float(full.xreplace(val))
                b = sum(float(ck.xreplace(val)) * t for ck, t in zip(co, thv)) + float(c0.xreplace(val))
                close([a], [b], f"{name}: p/z vs ξθ + ς")

    # forms: raw always; reduced when our θ differs
    forms = {"raw": list(range(nraw))}
    G = None
    if inspect_red["form"] == "reduced":
        combos = [parse_combination(t, d["index"]) for t in inspect_red["theta"]]
        pos = {a: k for k, a in enumerate(d["monos"])}
        G = [[sp.Integer(0)] * nraw for _ in combos]
        for r, combo in enumerate(combos):
            for coef, alpha in combo:
                G[r][pos[alpha]] = coef
        forms["reduced"] = [pos[combo[0][1]] for combo in combos]
        for r, k in enumerate(forms["reduced"]):
            assert G[r][k] == 1, f"{name}: θ_b[{r}] does not lead with its pivot"
    result = {"feature": name, "raw_dim": nraw, "forms": {}}
    for form, cols in forms.items():
        t1 = time.time()
        outs, syms = functions(d, cols)
        log(f"{name} [{form}]: outputs built in {time.time() - t1:.1f} s")
        res = {}
        for fn in FUNCS:
            args = (sorted(RATE, key=str) + [K[i, j] for i in range(2) for j in range(i, 3)]
                    + [KI[i, j] for i in range(2) for j in range(i, 3)] + d["s"]
                    + syms["theta"] + syms["y"] + syms["dy"] + syms["b"])
            # sympy's default cse (the table), and optimizations="basic" (a sensitivity)
            variants = {}
            for label, kw in CSE_VARIANTS:
                t2 = time.time()
                repl, reduced = sp.cse(outs[fn], **kw)
                c = count(repl, reduced)
                c["seconds"] = time.time() - t2
                c["outputs"] = len(reduced)
                variants[label] = (c, compile_cse(repl, reduced, args))
            cnt = variants["default"][0]
            for label, (c, _) in variants.items():
                if label != "default":
                    cnt[label] = c
            entry = dump[f"{name}::{fn}"]
            worst = 0.0
            prng = random.Random(seed + 17)
            for _ in range(npoints):
                val, ours, y, dy, b, lam, base_theta = check_point(name, d, inspect_raw, prng)
                th_raw = [prng.uniform(-1, 1) for _ in range(nraw)]
                th = [th_raw[k] for k in cols] if form == "raw" else \
                    [prng.uniform(-1, 1) for _ in cols]
                for k, x in enumerate(th):
                    val[syms["theta"][k]] = x
                for i in range(d["m"]):
                    val[syms["y"][i]], val[syms["dy"][i]], val[syms["b"][i]] = y[i], dy[i], b[i]
                mines = {label: f(*[val.get(a, 0.0) for a in args])
                         for label, (_, f) in variants.items()}
                # ours: reduced polynomials; the raw form through G
                if G is None or form == "reduced":
                    th_b = th
                else:
                    th_b = [sum(float(g) * x for g, x in zip(row, th)) for row in G]
                for k, x in enumerate(th_b):
                    ours[base_theta + k] = x
                ref = [eval_poly(o, ours) for o in entry["outputs"]]
                if form == "raw" and G is not None and fn in ("y_c", "w_zeta"):
                    nb = len(G)
                    m = d["m"]
                    nrow = 6 if fn == "y_c" else m
                    mat = [[sum(ref[r * nb + q] * float(G[q][k]) for q in range(nb))
                            for k in range(nraw)] for r in range(nrow)]
                    ref = [x for row in mat for x in row] + ref[nrow * nb:]
                for label, mine in mines.items():
                    worst = max(worst, close(mine, ref, f"{name}::{fn} [{form}, cse {label}]"))
            cnt["check_rel"] = worst
            res[fn] = cnt
            log(f"{name}::{fn} [{form}]: sympy cse {cnt['total']} ops "
                f"({cnt['seconds']:.1f} s), with optimizations='basic' {cnt['basic']['total']} "
                f"({cnt['basic']['seconds']:.1f} s); agrees with ours to {worst:.1e}")
        result["forms"][form] = res
    result["seconds"] = time.time() - t0
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("feature", choices=sorted(FEATURES))
    ap.add_argument("--dump", required=True, help="measure_builtins JSON (run.py step dump)")
    ap.add_argument("--raw-inspect", required=True, help="`vs inspect NAME --json --raw` output")
    ap.add_argument("--inspect", required=True, help="`vs inspect NAME --json` output")
    ap.add_argument("--out", required=True)
    ap.add_argument("--points", type=int, default=3)
    args = ap.parse_args()
    dump = {e["name"]: e for e in json.loads(Path(args.dump).read_text())}
    raw = json.loads(Path(args.raw_inspect).read_text())
    red = json.loads(Path(args.inspect).read_text())
    try:
        res = run_feature(args.feature, dump, raw, red, args.points,
                          log=lambda s: print(s, flush=True))
    except Mismatch as e:
        sys.exit(f"numerical check failed: {e}")
    Path(args.out).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
