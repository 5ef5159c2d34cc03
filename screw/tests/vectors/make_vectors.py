#!/usr/bin/env python3
"""Generate amb-screw's cross-check vectors with pytransform3d.

Run from anywhere (needs `pip install pytransform3d`):

    python3 screw/tests/vectors/make_vectors.py

It writes `pytransform3d_vectors.json` beside itself. The Rust test
`screw/tests/cross_check.rs` reads that file; it never runs Python.

Conventions (the same as amb-screw's): transforms are 4x4 homogeneous
matrices stored row-major; exponential coordinates are [omega, v] (rotation
first), pytransform3d's `Stheta`; screws are (axis, point closest to the
origin, angle in [0, pi], displacement d = pitch * angle), from
pytransform3d's screw parameters (q, s_axis, h) and theta. For a pure
translation pytransform3d returns theta = |t| and h = inf: that is stored as
angle 0, displacement |t|, point 0 (amb-screw's convention).
"""

import json
import pathlib

import numpy as np
import pytransform3d
import pytransform3d.rotations as pr
import pytransform3d.transformations as pt

SEED = 20261204
OUT = pathlib.Path(__file__).with_name("pytransform3d_vectors.json")


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def from_screw(axis, point, angle, displacement):
    """Transform of a screw, via pytransform3d's exponential map."""
    axis = unit(axis)
    point = np.asarray(point, dtype=float)
    stheta = np.r_[axis * angle, np.cross(point, axis) * angle + axis * displacement]
    return pt.transform_from_exponential_coordinates(stheta)


def log_case(name, transform):
    """Everything pytransform3d says about one transform."""
    stheta = pt.exponential_coordinates_from_transform(transform)
    if np.linalg.norm(stheta) == 0.0:
        screw = None
    else:
        screw_axis, theta = pt.screw_axis_from_exponential_coordinates(stheta)
        q, s_axis, h = pt.screw_parameters_from_screw_axis(screw_axis)
        if np.isinf(h):
            screw = {"axis": s_axis, "point": [0.0, 0.0, 0.0], "angle": 0.0, "displacement": theta}
        else:
            screw = {"axis": s_axis, "point": q, "angle": theta, "displacement": h * theta}
        screw = {k: np.asarray(v, dtype=float).tolist() if k in ("axis", "point") else float(v) for k, v in screw.items()}
    return {
        "name": name,
        "transform": np.asarray(transform, dtype=float).reshape(16).tolist(),
        "exp_coords": np.asarray(stheta, dtype=float).tolist(),
        "screw": screw,
        "adjoint": pt.adjoint_from_transform(transform).reshape(36).tolist(),
    }


def exp_case(name, stheta):
    stheta = np.asarray(stheta, dtype=float)
    return {
        "name": name,
        "exp_coords": stheta.tolist(),
        "transform": pt.transform_from_exponential_coordinates(stheta).reshape(16).tolist(),
    }


def dump(doc):
    """JSON with one case per line (readable diffs, exact float round trip)."""
    lines = ["{"]
    keys = list(doc)
    for i, key in enumerate(keys):
        comma = "," if i + 1 < len(keys) else ""
        value = doc[key]
        if isinstance(value, list):
            lines.append(f" {json.dumps(key)}: [")
            lines += [f"  {json.dumps(case)}" + ("," if j + 1 < len(value) else "") for j, case in enumerate(value)]
            lines.append(" ]" + comma)
        else:
            lines.append(f" {json.dumps(key)}: {json.dumps(value)}{comma}")
    lines.append("}")
    text = "\n".join(lines) + "\n"
    assert json.loads(text) == doc
    return text


def main():
    rng = np.random.default_rng(SEED)
    log_cases = []
    for i in range(60):
        rotation = pr.matrix_from_quaternion(pr.random_quaternion(rng))
        scale = [0.1, 1.0, 100.0][i % 3]  # metres: near, arm's length, far
        transform = pt.transform_from(rotation, rng.normal(size=3) * scale)
        log_cases.append(log_case(f"random {i} (|t| ~ {scale} m)", transform))

    axis = unit([0.3, -0.5, 0.8])
    near = [0.4, 0.1, -0.2]
    far = [120.0, -40.0, 75.0]
    edges = [
        ("identity", np.eye(4)),
        ("pure translation", pt.transform_from(np.eye(3), [0.3, -1.2, 2.0])),
        ("pure translation, tiny", pt.transform_from(np.eye(3), [1e-9, 0.0, -2e-9])),
        ("theta = 1e-9, axis near origin", from_screw(axis, near, 1e-9, 0.05)),
        ("theta = 1e-6, axis near origin", from_screw(axis, near, 1e-6, 0.0)),
        ("theta = pi/2, axis through origin", from_screw(axis, [0, 0, 0], np.pi / 2, 0.0)),
        ("theta = 2, axis through origin, helical", from_screw(axis, [0, 0, 0], 2.0, -0.7)),
        ("theta = 1, axis far from origin", from_screw(axis, far, 1.0, 0.2)),
        ("theta = pi - 1e-9, axis near origin", from_screw(axis, near, np.pi - 1e-9, 0.3)),
        ("theta = pi - 1e-9, axis far from origin", from_screw(axis, far, np.pi - 1e-9, -0.1)),
        ("theta = pi, axis near origin", from_screw(axis, near, np.pi, 0.0)),
        ("theta = pi about x, exact matrix", pt.transform_from(np.diag([1.0, -1.0, -1.0]), [0.0, 0.4, -0.2])),
        ("theta = pi about (1,1,0)/sqrt2", from_screw([1.0, 1.0, 0.0], [0.0, 0.0, 1.0], np.pi, 0.5)),
    ]
    log_cases += [log_case(name, transform) for name, transform in edges]

    exp_cases = []
    for i in range(40):
        omega = unit(rng.normal(size=3)) * rng.uniform(0.0, np.pi)
        exp_cases.append(exp_case(f"random {i}", np.r_[omega, rng.normal(size=3)]))
    exp_cases += [
        exp_case("zero", np.zeros(6)),
        exp_case("pure translation", [0.0, 0.0, 0.0, 0.5, -0.25, 2.0]),
        exp_case("|omega| = 1e-9", [1e-9, -2e-9, 0.5e-9, 0.3, 0.2, 0.1]),
        exp_case("|omega| = pi", np.r_[unit([1.0, 2.0, 2.0]) * np.pi, [0.1, 0.0, -0.3]]),
        exp_case("|omega| = 5 (beyond pi)", np.r_[unit([-1.0, 0.5, 0.2]) * 5.0, [1.0, 1.0, 1.0]]),
        exp_case("far translation", np.r_[[0.0, 0.0, 0.7], [150.0, -80.0, 30.0]]),
    ]

    doc = {
        "generator": "screw/tests/vectors/make_vectors.py",
        "library": f"pytransform3d {pytransform3d.__version__}, numpy {np.__version__}",
        "seed": SEED,
        "conventions": "transform: 4x4 row-major; exp_coords: [omega, v] (rotation first); "
        "screw: axis, point closest to origin (m), angle in [0, pi] (rad), displacement (m); "
        "adjoint: 6x6 row-major for [omega, v] twists",
        "log_cases": log_cases,
        "exp_cases": exp_cases,
    }
    OUT.write_text(dump(doc))
    print(f"wrote {len(log_cases)} log cases and {len(exp_cases)} exp cases to {OUT}")


if __name__ == "__main__":
    main()
