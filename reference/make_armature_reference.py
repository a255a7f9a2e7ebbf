#!/usr/bin/env python3
"""Golden dynamics of the UR5 with joint armature (reflected rotor inertia), from Pinocchio.

Usage:   python3 -m pip install pin numpy   &&   python3 make_armature_reference.py
(or `bench/peers/.venv/bin/python reference/make_armature_reference.py` once
`python3 bench/peers/run.py` has made that venv). Writes ur5_armature_dynamics.json next to
this script: 10 random states (fixed seed) of robots/ur5.urdf with `model.armature` set to
ARMATURE, i.e. H = crba + diag(armature), tau = rnea(q, qd, qdd) = H qdd + C qd + g and
qdd_aba = aba(q, qd, tau). Conventions (units, joint order, matrices as rows) are those of
make_reference.py. Pinocchio >= 3 adds the armature in crba, rnea and aba; the script checks
that it did (aba inverts rnea, and crba's diagonal moved by the armature) before writing.
"""
import json
from pathlib import Path

import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
SEED, N_SAMPLES = 7, 10
# kg m^2 per joint: MuJoCo Menagerie's UR5e uses 0.1 on every joint; the base joints here
# get more, so that a wrong diagonal index shows.
ARMATURE = [0.4, 0.4, 0.2, 0.1, 0.1, 0.05]


def main():
    urdf = str(HERE / "robots" / "ur5.urdf")
    bare_model = pin.buildModelFromUrdf(urdf)
    bare = bare_model.createData()
    model = pin.buildModelFromUrdf(urdf)
    model.armature = np.array(ARMATURE)
    data = model.createData()
    rng = np.random.default_rng(SEED)
    samples = []
    for _ in range(N_SAMPLES):
        q = rng.uniform(-np.pi, np.pi, model.nq)
        qd = rng.uniform(-1.0, 1.0, model.nv)
        qdd = rng.uniform(-1.0, 1.0, model.nv)
        h = pin.crba(model, data, q).copy()
        h = np.triu(h) + np.triu(h, 1).T
        h0 = pin.crba(bare_model, bare, q).copy()
        assert np.allclose(np.diag(h) - np.diag(h0), ARMATURE, atol=1e-12), "crba ignores armature"
        tau = pin.rnea(model, data, q, qd, qdd).copy()
        back = pin.aba(model, data, q, qd, tau).copy()
        assert np.max(np.abs(back - qdd)) < 1e-9, "aba does not invert rnea"
        samples.append({
            "q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist(), "tau": tau.tolist(),
            "H": h.tolist(), "qdd_aba": back.tolist(),
        })
    out = {
        "robot": "ur5",
        "urdf": "robots/ur5.urdf",
        "pinocchio_version": pin.__version__,
        "seed": SEED,
        "armature": ARMATURE,
        "joint_names": [model.names[i] for i in range(1, model.njoints)],
        "conventions": "as make_reference.py; H = crba with model.armature on the diagonal, "
                       "tau = rnea(q, qd, qdd), qdd_aba = aba(q, qd, tau)",
        "samples": samples,
    }
    (HERE / "ur5_armature_dynamics.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
