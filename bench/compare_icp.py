#!/usr/bin/env python3
"""Time amb's ICP against Open3D 0.20 and small_gicp 1.0 on the same data.

``icp_bench`` (``cargo run --release --example icp_bench``) exports a
simulated pair: a surfel model of a hand built from frame A (``model.ply``,
frame-A camera coordinates, metres, with normals), every valid point of
frame B (``frame.ply``, ~300k points with normals), the true motion model ->
frame B (``gt.txt``), the initial guess (``init.txt``, the identity) and its
own figures (``metrics.json``). This script registers model (source) onto
frame (target) with the other libraries, on exactly those files, in the same
run as amb, all single-threaded, and writes a comparison table.

Install (Python 3.11)::

    pip install open3d==0.20.0 small-gicp      # or: pip install -r bench/requirements.txt
    apt-get install -y libusb-1.0-0 libgl1 libegl1 libgomp1 libx11-6   # Debian 12

Open3D 0.20's wheel links libusb-1.0.so.0 (missing on a fresh Debian image:
``ImportError: libusb-1.0.so.0``) and libGL/libEGL/libX11 (usually present).

Run from anywhere::

    python3 bench/compare_icp.py                       # runs icp_bench via cargo first
    python3 bench/compare_icp.py --amb-bin target/release/examples/icp_bench
    python3 bench/compare_icp.py --no-run-amb --dir out/icp_bench

Protocol and fairness choices
-----------------------------
* One thread everywhere: ``OMP_NUM_THREADS=1`` is set before Open3D or
  small_gicp is imported (and for the amb child process), every small_gicp
  call gets ``num_threads=1``. Each timed section also measures process CPU
  time; a CPU/wall ratio well above 1 means a library ran threads anyway and
  is reported as a warning.
* Wall time with ``time.perf_counter`` around the per-frame work only; the
  median over ``--runs`` runs is reported, after one untimed warm-up call.
  amb runs ``--amb-runs`` times (default 1000): its 30 runs would last
  about 45 ms against Open3D's 1.5 s, and on a shared machine a slow spell
  of a few hundred milliseconds then holds all of amb's sample or none of
  it (one round's ratio came out 57x and the next 34x); a sample that
  spans about as long as the others' meets the machine as they do.
* Rounds: with ``--rounds R`` (default 3) the whole sequence (amb, Open3D,
  small_gicp) runs R times, interleaved, so that a change of the machine's
  speed while the script runs (on a shared machine timings drift by up to
  half within minutes) reaches every library alike. Each method's figure
  is the median of its R round medians, and each speed-up is the median of
  the R ratios taken within a round (its range is reported too). The data
  are the same every round (icp_bench is deterministic for a seed).
  Converting numpy arrays into each library's point-cloud type is a copy of
  the input, not registration work, and is done outside the timed section
  (amb's figure likewise starts from its own in-memory cloud).
* amb: ``icp_ms_median`` from ``metrics.json``: ``amb_icp::align`` to its
  stopping rule, including its projective association (no k-d tree needed:
  frame B is an organised image). Its errors are computed in Rust the same
  way as here. Building frame B's organised cloud with normals
  (``cloud_ms_median``) is not in that figure; an extra row adds it, for
  comparison with small_gicp, which has to estimate the frame's normals or
  covariances itself.
* Open3D: point-to-plane ``registration_icp(model, frame, d, init,
  TransformationEstimationPointToPlane(), ICPConvergenceCriteria(1e-6, 1e-6,
  30))`` with frame normals taken from ``frame.ply`` (not re-estimated).
  ``registration_icp`` builds the target's k-d tree inside every call, so that
  per-frame cost is timed; building that tree alone is timed separately for
  information. Open3D does not report its iteration count: the script finds
  it as the smallest ``max_iteration`` whose transform is within 1e-9 of the
  final one (its later iterations only change it by round-off, ~1e-15).
* small_gicp: the model is persistent across frames, so its covariances are
  estimated once, outside the timed section. Per frame, the timed section is
  ``KdTree(frame)`` + the frame's covariances (GICP) or normals (PLANE_ICP;
  small_gicp 1.0's Python API cannot take given normals: ``PointCloud.normals()``
  returns a copy) + ``align``, all with ``num_threads=1``. Covariances and
  normals use ``num_neighbors=10`` (the default of small_gicp's own
  ``preprocess_points``). ``max_iterations=30`` as for the others; the stopping
  thresholds are tightened from small_gicp's defaults (0.1 deg, 1 mm, coarser
  than the errors measured here) to ``SG_ROTATION_EPS`` / ``SG_TRANSLATION_EPS``.
  Methods: GICP (its fastest, per its docs), PLANE_ICP and point-to-point ICP.
  The frame is not downsampled; ``--downsample RES`` adds GICP rows on a
  voxel-downsampled frame (downsampling timed too), reported besides, never
  instead of, the full-frame rows.
* ``max_correspondence_distance``: every library is run at each distance in
  ``--distances`` (default 0.02 m and 0.05 m; amb rejects pairs farther than
  0.05 m).
* Accuracy: E = inverse(gt) @ T_est; rotation error = angle of E in degrees
  (atan2 of |sin| and cos, accurate for small angles); translation error =
  |E c - c| in mm at the score point c: ``--score-point`` if given, else
  ``metrics.json``'s ``score_point``, else the centroid of model.ply's points.
  If amb measured its error at another point, the two translation figures
  differ by at most rot_err * |c_amb - c|; the script warns when it cannot
  tell which point amb used.

Outputs: a markdown table on stdout, DIR/compare.json (every number) and
DIR/compare.md (the table, the command line and the versions).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

# Must be set before open3d / small_gicp (OpenMP) are loaded.
os.environ["OMP_NUM_THREADS"] = "1"

import numpy as np  # noqa: E402  (after the environment is set)

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_DIR = REPO_ROOT / "out" / "icp_bench"
PIP_HINT = "pip install open3d==0.20.0 small-gicp   (or: pip install -r bench/requirements.txt)"
APT_HINT = "apt-get install -y libusb-1.0-0 libgl1 libegl1 libgomp1 libx11-6"
REQUIRED_FILES = ("model.ply", "frame.ply", "gt.txt", "init.txt", "metrics.json")
MAX_ITERATIONS = 30
O3D_RELATIVE_FITNESS = 1e-6
O3D_RELATIVE_RMSE = 1e-6
O3D_SAME_TRANSFORM = 1e-9  # max abs difference of 4x4 entries (m, rad-ish)
SG_NUM_NEIGHBORS = 10
SG_ROTATION_EPS = 1e-4  # rad (small_gicp default: 0.1 deg = 1.75e-3)
SG_TRANSLATION_EPS = 1e-5  # m (small_gicp default: 1e-3)
SG_METHODS = ("GICP", "PLANE_ICP", "ICP")
CPU_WALL_WARN = 1.2  # above: the library ran more than one thread
CPU_WALL_BUSY = 0.9  # below: the process was preempted (machine busy)
PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


class BenchError(Exception):
    """A problem the user must fix (missing file, missing package, bad data)."""


# --------------------------------------------------------------------------
# Input
# --------------------------------------------------------------------------


def read_ply_vertices(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Reads x,y,z and nx,ny,nz of a PLY file's vertex element (float64, Nx3).

    Handles binary little/big-endian and ascii files whose elements before
    ``vertex`` have no list properties; extra vertex properties are skipped.
    """
    data = path.read_bytes()
    marker = data.find(b"end_header")
    if not data.startswith(b"ply") or marker < 0:
        raise BenchError(f"{path}: not a PLY file")
    body_start = data.index(b"\n", marker) + 1
    lines = data[:body_start].decode("ascii", "replace").splitlines()
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    for line in lines:
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "format":
            fmt = tok[1]
        elif tok[0] == "element":
            elements.append((tok[1], int(tok[2]), []))
        elif tok[0] == "property":
            if not elements:
                raise BenchError(f"{path}: property before any element")
            if tok[1] == "list":
                elements[-1][2].append((tok[-1], "list"))
            elif tok[1] in PLY_TYPES:
                elements[-1][2].append((tok[2], PLY_TYPES[tok[1]]))
            else:
                raise BenchError(f"{path}: unknown PLY type {tok[1]!r}")
    endian = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt or "")
    if endian is None and fmt != "ascii":
        raise BenchError(f"{path}: unsupported PLY format {fmt!r}")

    offset = body_start
    text_rows = data[body_start:].decode("ascii", "replace").splitlines() if fmt == "ascii" else None
    row = 0
    for name, count, props in elements:
        if any(kind == "list" for _, kind in props):
            if name == "vertex":
                raise BenchError(f"{path}: list property in the vertex element")
            raise BenchError(f"{path}: element {name!r} with a list precedes vertex")
        dtype = np.dtype([(p, (endian or "<") + kind) for p, kind in props])
        if name != "vertex":
            offset += dtype.itemsize * count
            row += count
            continue
        if text_rows is not None:
            table = np.array([r.split() for r in text_rows[row:row + count]], dtype=np.float64)
            cols = {p: table[:, i] for i, (p, _) in enumerate(props)}
        else:
            if len(data) < offset + dtype.itemsize * count:
                raise BenchError(f"{path}: file is shorter than its header says")
            arr = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
            cols = {p: arr[p] for p, _ in props}
        missing = [p for p in ("x", "y", "z", "nx", "ny", "nz") if p not in cols]
        if missing:
            raise BenchError(f"{path}: vertex element lacks {', '.join(missing)}")
        xyz = np.stack([cols["x"], cols["y"], cols["z"]], axis=1).astype(np.float64)
        nrm = np.stack([cols["nx"], cols["ny"], cols["nz"]], axis=1).astype(np.float64)
        if not (np.isfinite(xyz).all() and np.isfinite(nrm).all()):
            raise BenchError(f"{path}: non-finite positions or normals")
        if count == 0:
            raise BenchError(f"{path}: no vertices")
        return xyz, nrm
    raise BenchError(f"{path}: no vertex element")


def read_matrix(path: Path) -> np.ndarray:
    """Reads a row-major 4x4 matrix written as 16 numbers."""
    try:
        values = [float(v) for v in path.read_text().split()]
    except ValueError as exc:
        raise BenchError(f"{path}: not a list of numbers ({exc})") from exc
    if len(values) != 16:
        raise BenchError(f"{path}: expected 16 numbers, found {len(values)}")
    return np.array(values, dtype=np.float64).reshape(4, 4)


@dataclass
class Dataset:
    model_xyz: np.ndarray
    model_normals: np.ndarray
    frame_xyz: np.ndarray
    frame_normals: np.ndarray
    gt: np.ndarray
    init: np.ndarray
    metrics: dict


def load_dataset(directory: Path) -> Dataset:
    if not directory.is_dir():
        raise BenchError(f"{directory}: no such folder (run icp_bench with --out {directory}, or pass --run-amb)")
    missing = [f for f in REQUIRED_FILES if not (directory / f).is_file()]
    if missing:
        raise BenchError(f"{directory}: missing {', '.join(missing)} (re-run icp_bench --out {directory})")
    try:
        metrics = json.loads((directory / "metrics.json").read_text())
    except json.JSONDecodeError as exc:
        raise BenchError(f"{directory / 'metrics.json'}: invalid JSON ({exc})") from exc
    for key in ("icp_ms_median", "rot_err_deg", "trans_err_mm"):
        if key not in metrics:
            raise BenchError(f"{directory / 'metrics.json'}: no {key!r}")
    model_xyz, model_normals = read_ply_vertices(directory / "model.ply")
    frame_xyz, frame_normals = read_ply_vertices(directory / "frame.ply")
    return Dataset(
        model_xyz, model_normals, frame_xyz, frame_normals,
        read_matrix(directory / "gt.txt"), read_matrix(directory / "init.txt"), metrics,
    )


def import_libraries():
    """Imports open3d and small_gicp, or fails with the pip command to run."""
    try:
        import open3d as o3d
        import small_gicp
    except ImportError as exc:
        hint = f"\n  system libraries (Debian): {APT_HINT}" if ".so" in str(exc) else ""
        raise BenchError(f"cannot import a benchmark dependency: {exc}\n  install with: {PIP_HINT}{hint}") from exc
    return o3d, small_gicp


def versions(o3d) -> dict:
    from importlib.metadata import PackageNotFoundError, version

    def dist(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "unknown"

    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "open3d": o3d.__version__,
        "small_gicp": dist("small_gicp"),  # the module has no __version__
    }


# --------------------------------------------------------------------------
# amb
# --------------------------------------------------------------------------


def run_amb(directory: Path, runs: int, amb_bin: Path | None, built: bool = False,
            extra: list[str] | None = None) -> list[str]:
    """Runs icp_bench so that it writes a fresh export into directory
    (with --built: the ~15k-surfel model built by turning the wrist; extra:
    more icp_bench arguments, e.g. the measurement setting)."""
    args = ["--out", str(directory), "--seed", "0", "--runs", str(runs)]
    if built:
        args.append("--built")
    args.extend(extra or [])
    if amb_bin is not None:
        if not amb_bin.is_file():
            raise BenchError(f"{amb_bin}: no such binary (build it with cargo build --release --example icp_bench)")
        cmd = [str(amb_bin), *args]
    else:
        cmd = ["cargo", "run", "--release", "--example", "icp_bench", "--", *args]
    env = dict(os.environ, OMP_NUM_THREADS="1", RAYON_NUM_THREADS="1")
    print(f"$ {shlex.join(cmd)}", file=sys.stderr, flush=True)
    try:
        subprocess.run(cmd, cwd=REPO_ROOT, env=env, check=True, stdout=subprocess.DEVNULL)
    except FileNotFoundError as exc:
        raise BenchError(f"cannot run {cmd[0]}: {exc}") from exc
    except subprocess.CalledProcessError as exc:
        raise BenchError(f"icp_bench failed with exit code {exc.returncode}") from exc
    return cmd


# --------------------------------------------------------------------------
# Scoring and timing
# --------------------------------------------------------------------------


def rotation_angle_deg(rot: np.ndarray) -> float:
    sin = 0.5 * math.sqrt(
        (rot[2, 1] - rot[1, 2]) ** 2 + (rot[0, 2] - rot[2, 0]) ** 2 + (rot[1, 0] - rot[0, 1]) ** 2
    )
    cos = 0.5 * (np.trace(rot) - 1.0)
    return math.degrees(math.atan2(sin, cos))


def pose_errors(gt: np.ndarray, estimate: np.ndarray, point: np.ndarray) -> tuple[float, float]:
    """(rotation error in degrees, translation error in mm at point)."""
    err = np.linalg.solve(gt, estimate)
    moved = err[:3, :3] @ point + err[:3, 3]
    return rotation_angle_deg(err[:3, :3]), float(np.linalg.norm(moved - point) * 1e3)


@dataclass
class Timer:
    """Accumulates wall and CPU time of named phases over runs."""

    wall: dict[str, list[float]] = field(default_factory=dict)
    cpu_total: float = 0.0
    wall_total: float = 0.0

    def add(self, phase: str, wall_s: float) -> None:
        self.wall.setdefault(phase, []).append(wall_s * 1e3)

    def medians(self) -> dict[str, float]:
        return {k: statistics.median(v) for k, v in self.wall.items()}


@dataclass
class Result:
    name: str
    library: str
    params: dict
    median_ms: float
    phases_ms: dict
    cpu_wall_ratio: float | None
    rot_err_deg: float
    trans_err_mm: float
    iterations: int | None
    converged: bool | None
    extra: dict = field(default_factory=dict)


def timed_runs(runs: int, once):
    """Calls once(timer) runs + 1 times (the first untimed) and returns the
    timer and the last return value. once records its phases in the timer."""
    once(Timer())  # warm-up
    timer = Timer()
    value = None
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.process_time()
        value = once(timer)
        timer.wall_total += time.perf_counter() - w0
        timer.cpu_total += time.process_time() - c0
    return timer, value


def cpu_wall(timer: Timer) -> float | None:
    return timer.cpu_total / timer.wall_total if timer.wall_total > 0 else None


def bench_open3d(o3d, data: Dataset, distance: float, runs: int, point: np.ndarray) -> Result:
    reg = o3d.pipelines.registration
    vec = o3d.utility.Vector3dVector
    source = o3d.geometry.PointCloud(vec(data.model_xyz))
    source.normals = vec(data.model_normals)
    target = o3d.geometry.PointCloud(vec(data.frame_xyz))
    target.normals = vec(data.frame_normals)  # given, not re-estimated

    def icp(max_iteration: int):
        return reg.registration_icp(
            source, target, distance, data.init,
            reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(
                relative_fitness=O3D_RELATIVE_FITNESS,
                relative_rmse=O3D_RELATIVE_RMSE,
                max_iteration=max_iteration,
            ),
        )

    def once(timer: Timer):
        t0 = time.perf_counter()
        result = icp(MAX_ITERATIONS)  # builds the target's k-d tree inside
        timer.add("registration_icp", time.perf_counter() - t0)
        return result

    timer, result = timed_runs(runs, once)
    final = np.asarray(result.transformation)

    # Informational: the k-d tree build that registration_icp repeats per call.
    tree_ms = []
    for _ in range(max(3, min(runs, 10))):
        t0 = time.perf_counter()
        o3d.geometry.KDTreeFlann(target)
        tree_ms.append((time.perf_counter() - t0) * 1e3)

    # Iteration count (Open3D reports none): the smallest cap whose transform
    # matches the final one. Open3D's last iterations change it by ~1e-15
    # (round-off), hence a tolerance rather than equality.
    lo, hi = 1, MAX_ITERATIONS
    while lo < hi:
        mid = (lo + hi) // 2
        if np.abs(np.asarray(icp(mid).transformation) - final).max() <= O3D_SAME_TRANSFORM:
            hi = mid
        else:
            lo = mid + 1
    rot, trans = pose_errors(data.gt, final, point)
    return Result(
        name=f"Open3D point-to-plane, d={distance:g} m",
        library="open3d",
        params={"max_correspondence_distance": distance, "max_iteration": MAX_ITERATIONS,
                "relative_fitness": O3D_RELATIVE_FITNESS, "relative_rmse": O3D_RELATIVE_RMSE,
                "target_normals": "given (frame.ply)"},
        median_ms=statistics.median(timer.wall["registration_icp"]),
        phases_ms={**timer.medians(), "kdtree_build_alone (info, included above)": statistics.median(tree_ms)},
        cpu_wall_ratio=cpu_wall(timer),
        rot_err_deg=rot, trans_err_mm=trans,
        iterations=lo, converged=lo < MAX_ITERATIONS,  # "converged": stopped changing before the cap
        extra={"fitness": result.fitness, "inlier_rmse_mm": result.inlier_rmse * 1e3,
               "correspondences": len(result.correspondence_set), "T": final.tolist()},
    )


def bench_small_gicp(sg, data: Dataset, method: str, distance: float, runs: int,
                     point: np.ndarray, downsample: float = 0.0) -> Result:
    source = sg.PointCloud(data.model_xyz)
    if method == "GICP":
        # Persistent model: preprocessed once, outside the timed section.
        sg.estimate_covariances(source, num_neighbors=SG_NUM_NEIGHBORS, num_threads=1)
    frame_sizes = []

    def once(timer: Timer):
        # Conversion of the input array (a copy) is not timed, as for Open3D.
        target = None if downsample > 0 else sg.PointCloud(data.frame_xyz)
        start = t0 = time.perf_counter()
        if downsample > 0:
            target = sg.voxelgrid_sampling(data.frame_xyz, downsample, num_threads=1)
            t0 = time.perf_counter()
            timer.add("voxelgrid_sampling", t0 - start)
        tree = sg.KdTree(target, num_threads=1)
        t1 = time.perf_counter()
        if method == "GICP":
            sg.estimate_covariances(target, tree, num_neighbors=SG_NUM_NEIGHBORS, num_threads=1)
        elif method == "PLANE_ICP":
            sg.estimate_normals(target, tree, num_neighbors=SG_NUM_NEIGHBORS, num_threads=1)
        t2 = time.perf_counter()
        result = sg.align(
            target, source, tree,
            init_T_target_source=data.init,
            registration_type=method,
            max_correspondence_distance=distance,
            num_threads=1,
            max_iterations=MAX_ITERATIONS,
            rotation_epsilon=SG_ROTATION_EPS,
            translation_epsilon=SG_TRANSLATION_EPS,
        )
        t3 = time.perf_counter()
        timer.add("kdtree", t1 - t0)
        if method != "ICP":
            timer.add("covariances" if method == "GICP" else "normals", t2 - t1)
        timer.add("align", t3 - t2)
        timer.add("total", t3 - start)
        frame_sizes.append(target.size())
        return result

    timer, result = timed_runs(runs, once)
    estimate = np.asarray(result.T_target_source)
    rot, trans = pose_errors(data.gt, estimate, point)
    label = {"GICP": "GICP", "PLANE_ICP": "point-to-plane", "ICP": "point-to-point"}[method]
    name = f"small_gicp {label}, d={distance:g} m"
    if downsample > 0:
        name += f", frame voxel {downsample * 1e3:g} mm ({frame_sizes[-1]} pts)"
    phases = timer.medians()
    return Result(
        name=name,
        library="small_gicp",
        params={"registration_type": method, "max_correspondence_distance": distance,
                "max_iterations": MAX_ITERATIONS, "rotation_epsilon": SG_ROTATION_EPS,
                "translation_epsilon": SG_TRANSLATION_EPS, "num_neighbors": SG_NUM_NEIGHBORS,
                "downsampling_resolution": downsample or None, "frame_points_used": frame_sizes[-1],
                "model_preprocessing": "covariances once, untimed" if method == "GICP" else "none"},
        median_ms=phases.pop("total"),
        phases_ms=phases,
        cpu_wall_ratio=cpu_wall(timer),
        rot_err_deg=rot, trans_err_mm=trans,
        # RegistrationResult.iterations is the 0-based index of the last iteration.
        iterations=result.iterations + 1, converged=result.converged,
        extra={"num_inliers": result.num_inliers, "error": result.error, "T": estimate.tolist()},
    )


# --------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------


def score_point(data: Dataset, override: list[float] | None) -> tuple[np.ndarray, str]:
    if override is not None:
        return np.array(override, dtype=np.float64), "--score-point"
    if "score_point" in data.metrics:
        sp = np.array(data.metrics["score_point"], dtype=np.float64)
        if sp.shape != (3,):
            raise BenchError("metrics.json: score_point must be [x, y, z]")
        return sp, "metrics.json score_point"
    return data.model_xyz.mean(axis=0), "centroid of model.ply (metrics.json has no score_point)"


def amb_results(metrics: dict) -> list[Result]:
    icp_ms = float(metrics["icp_ms_median"])
    rows = [Result(
        name="amb (amb_icp::align, projective association)",
        library="amb", params={"runs": metrics.get("runs"), "max_iterations": metrics.get("max_iterations")},
        median_ms=icp_ms, phases_ms={}, cpu_wall_ratio=None,
        rot_err_deg=float(metrics["rot_err_deg"]), trans_err_mm=float(metrics["trans_err_mm"]),
        iterations=metrics.get("iterations"),
        converged=None if "status" not in metrics else metrics["status"] == "Converged",
        extra={"status": metrics.get("status")},
    )]
    if "cloud_ms_median" in metrics:
        cloud_ms = float(metrics["cloud_ms_median"])
        rows.append(Result(
            name="amb incl. building frame B's cloud + normals",
            library="amb", params={"cloud_ms_median": cloud_ms},
            median_ms=cloud_ms + icp_ms, phases_ms={"cloud": cloud_ms, "icp": icp_ms},
            cpu_wall_ratio=None, rot_err_deg=rows[0].rot_err_deg, trans_err_mm=rows[0].trans_err_mm,
            iterations=rows[0].iterations, converged=rows[0].converged,
        ))
    return rows


def fmt(value, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def one_round(o3d, sg, data: Dataset, args: argparse.Namespace, point: np.ndarray) -> list[Result]:
    """Every method once on data, amb's figure from its metrics.json."""
    print(f"model {len(data.model_xyz)} points, frame {len(data.frame_xyz)} points; "
          f"score point {np.round(point, 4).tolist()}", file=sys.stderr, flush=True)
    results = amb_results(data.metrics)
    for d in args.distances:
        print(f"Open3D point-to-plane d={d:g} ...", file=sys.stderr, flush=True)
        results.append(bench_open3d(o3d, data, d, args.runs, point))
    for method in SG_METHODS:
        for d in args.distances:
            print(f"small_gicp {method} d={d:g} ...", file=sys.stderr, flush=True)
            results.append(bench_small_gicp(sg, data, method, d, args.runs, point))
    if args.downsample > 0:
        for d in args.distances:
            print(f"small_gicp GICP d={d:g} voxel {args.downsample:g} ...", file=sys.stderr, flush=True)
            results.append(bench_small_gicp(sg, data, "GICP", d, args.runs, point, args.downsample))
    return results


def combine_rounds(rounds: list[list[Result]]) -> list[Result]:
    """Per method, the median of its round medians, its round medians
    (``extra["round_ms"]``) and the speed-ups of amb within each round
    (``extra["round_speedups"]``: their ms / amb's ms of the same round;
    ``speedup`` is their median). Errors and iterations are the last
    round's (every round computes the same)."""
    combined = []
    for i, last in enumerate(rounds[-1]):
        ms = [r[i].median_ms for r in rounds]
        speedups = [r[i].median_ms / r[0].median_ms for r in rounds]
        extra = dict(last.extra)
        extra.update(round_ms=ms, round_speedups=speedups, speedup=statistics.median(speedups))
        combined.append(Result(**{**last.__dict__, "median_ms": statistics.median(ms), "extra": extra}))
    return combined


def markdown_table(results: list[Result]) -> str:
    rounds = len(results[0].extra["round_ms"])
    lines = [
        f"| method | median ms (1 thread; median of {rounds} rounds) | rot err ° | trans err mm | iterations "
        "| speed-up of amb (their ms / amb ms; median of the rounds' ratios, and their range) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        its = fmt(r.iterations, "d")
        if r.converged is False and r.iterations is not None:
            its += " (cap)" if r.iterations >= MAX_ITERATIONS else " (not conv.)"
        ratios = r.extra["round_speedups"]
        spread = f" ({min(ratios):.1f}–{max(ratios):.1f})" if len(ratios) > 1 else ""
        speed = "1.00 (ref)" if r is results[0] else f"{r.extra['speedup']:.2f}×{spread}"
        lines.append(
            f"| {r.name} | {r.median_ms:.2f} | {r.rot_err_deg:.4f} | {r.trans_err_mm:.4f} | {its} | {speed} |"
        )
    return "\n".join(lines)


def phase_lines(results: list[Result]) -> str:
    out = []
    for r in results:
        if r.phases_ms:
            parts = ", ".join(f"{k} {v:.2f}" for k, v in r.phases_ms.items())
            ratio = "" if r.cpu_wall_ratio is None else f"; CPU/wall {r.cpu_wall_ratio:.2f}"
            out.append(f"- {r.name}: {parts} ms (medians){ratio}")
    return "\n".join(out)


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dir", type=Path, default=DEFAULT_DIR,
                   help=f"icp_bench export folder (default: {DEFAULT_DIR.relative_to(REPO_ROOT)} under the repo root)")
    p.add_argument("--runs", type=int, default=30, help="timed runs per method (default 30)")
    p.add_argument("--amb-runs", type=int, default=1000,
                   help="timed runs of amb (icp_bench --runs; default 1000): amb's runs take about "
                        "1.5 ms, so that its sample spans about as long as the others' 30 runs")
    p.add_argument("--rounds", type=int, default=3,
                   help="interleaved rounds of all methods; figures are medians over rounds (default 3)")
    p.add_argument("--built", action="store_true",
                   help="pass --built to icp_bench (model built by a 180-degree wrist turn)")
    p.add_argument("--run-amb", action=argparse.BooleanOptionalAction, default=True,
                   help="run icp_bench first (default on), so all are timed in the same run")
    p.add_argument("--amb-args", type=shlex.split, default=[],
                   help="more icp_bench arguments, quoted as one, e.g. "
                        "--amb-args '--erosion 1 --photometric-weight 0.5' (the measurement setting)")
    p.add_argument("--amb-bin", type=Path, default=None,
                   help="prebuilt icp_bench binary to run instead of cargo run --release --example icp_bench")
    p.add_argument("--distances", type=lambda s: [float(x) for x in s.split(",")], default=[0.02, 0.05],
                   help="max correspondence distances in metres, comma-separated (default 0.02,0.05)")
    p.add_argument("--downsample", type=float, default=0.0,
                   help="also run small_gicp GICP on the frame voxel-downsampled at this size in metres "
                        "(in addition to the full frame; default off)")
    p.add_argument("--score-point", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="point (frame-A camera coords, m) for translation errors; "
                        "default metrics.json's score_point, else model.ply's centroid")
    args = p.parse_args(argv)
    if args.runs < 1 or args.amb_runs < 1:
        p.error("--runs and --amb-runs must be at least 1")
    if args.rounds < 1:
        p.error("--rounds must be at least 1")
    if not args.distances or any(d <= 0 for d in args.distances):
        p.error("--distances must be positive")
    return args


def main(argv: list[str]) -> int:
    args = parse_args(argv)
    directory = args.dir.resolve()
    o3d, sg = import_libraries()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)

    rounds: list[list[Result]] = []
    amb_cmd = None
    amb_bin = args.amb_bin.resolve() if args.amb_bin else None
    for k in range(args.rounds):
        print(f"round {k + 1} of {args.rounds}", file=sys.stderr, flush=True)
        if args.run_amb:
            amb_cmd = run_amb(directory, args.amb_runs, amb_bin, args.built, args.amb_args)
        data = load_dataset(directory)
        point, point_source = score_point(data, args.score_point)
        rounds.append(one_round(o3d, sg, data, args, point))
    results = combine_rounds(rounds)
    notes = []
    if "score_point" not in data.metrics and args.score_point is None:
        notes.append(
            "metrics.json has no score_point: translation errors of Open3D/small_gicp are measured at "
            f"model.ply's centroid {np.round(point, 4).tolist()}, amb's at whatever point icp_bench used "
            "(the figures differ by at most rot_err * distance between the two points)."
        )
    for r in results:
        if r.cpu_wall_ratio is not None and r.cpu_wall_ratio > CPU_WALL_WARN:
            notes.append(f"{r.name}: CPU/wall {r.cpu_wall_ratio:.2f} > {CPU_WALL_WARN}: it used more than one thread")
    busy = [r.name for r in results if r.cpu_wall_ratio is not None and r.cpu_wall_ratio < CPU_WALL_BUSY]
    load = os.getloadavg()
    if busy:
        notes.append(
            f"CPU/wall < {CPU_WALL_BUSY} for {len(busy)} of the Python methods (load average "
            f"{load[0]:.2f} on {os.cpu_count()} cores): other processes took the CPU, so their times are "
            "inflated; re-run on an idle machine (amb's figure may or may not have been taken under the same load)."
        )

    table = markdown_table(results)
    print(table)
    for n in notes:
        print(f"\nnote: {n}")
    write_reports(directory, args.runs, data, results, table, notes, versions(o3d), amb_cmd, point, point_source)
    print(f"\nwrote {directory / 'compare.json'} and {directory / 'compare.md'}", file=sys.stderr)
    return 0


def write_reports(directory: Path, runs: int, data: Dataset, results: list[Result], table: str,
                  notes: list[str], vers: dict, amb_cmd: list[str] | None,
                  point: np.ndarray, point_source: str) -> None:
    """Writes DIR/compare.json (every number) and DIR/compare.md (the table)."""
    command = shlex.join([sys.executable, *sys.argv])
    load = os.getloadavg()
    report = {
        "command": command,
        "amb_command": shlex.join(amb_cmd) if amb_cmd else None,
        "versions": vers,
        "dir": str(directory),
        "runs": runs,
        "amb_runs": data.metrics.get("runs"),
        "model_points": len(data.model_xyz),
        "frame_points": len(data.frame_xyz),
        "score_point": point.tolist(),
        "score_point_source": point_source,
        "load_average_at_end": list(load),
        "cpu_count": os.cpu_count(),
        "threads": {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"), "small_gicp_num_threads": 1},
        "amb_metrics": data.metrics,
        "rounds": len(results[0].extra["round_ms"]),
        "results": [
            {**r.__dict__, "speedup_of_amb": r.extra["speedup"]} for r in results
        ],
        "notes": notes,
    }
    (directory / "compare.json").write_text(json.dumps(report, indent=2) + "\n")
    md = [
        "# ICP comparison: amb vs Open3D vs small_gicp",
        "",
        f"Data: `{directory}` (model {len(data.model_xyz)} points, frame {len(data.frame_xyz)} points); "
        f"{runs} timed runs per Python method, amb {data.metrics.get('runs', '?')} runs, in "
        f"{len(results[0].extra['round_ms'])} interleaved rounds; "
        f"translation error at {np.round(point, 4).tolist()} ({point_source}). "
        "Iterations: amb and small_gicp as reported (small_gicp's 0-based index + 1); Open3D's is the "
        "smallest max_iteration giving the same transform (within 1e-9). \"(cap)\": stopped by the 30-iteration cap.",
        "",
        table,
        "",
        "Per-phase medians (ms):",
        "",
        phase_lines(results),
        "",
        f"Command: `{command}`" + (f"  \namb: `{shlex.join(amb_cmd)}`" if amb_cmd else ""),
        "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in vers.items()),
        "",
        *[f"Note: {n}\n" for n in notes],
    ]
    (directory / "compare.md").write_text("\n".join(md).rstrip() + "\n")


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except BenchError as exc:
        print(f"compare_icp: error: {exc}", file=sys.stderr)
        sys.exit(1)
