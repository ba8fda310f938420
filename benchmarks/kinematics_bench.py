"""Kinematics benchmark: batched FK + backbone throughput, single-call latencies.

Run: ``python -m benchmarks.kinematics_bench [--batch 20000] [--repeats 7]``. Reports

- batched forward kinematics + backbone (3 sections x 20 points) in section evaluations
  per second (one section evaluation = one arc's points/tangents at 20 samples plus its
  frame), NumPy vectorised and CasADi ``map``;
- single-call latency of the tip transform (NumPy, CasADi Function) and of the tip
  Jacobian (CasADi Function), median over many calls.

Pin to one core for the target (``taskset -c 0``); OpenBLAS threads are irrelevant here
(no BLAS calls on the hot path). Not a test: numbers are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time

import numpy as np

from kinematics import Robot, RobotFunctions

ROBOT = {
    "sections": [
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.04,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.015,
                       "tension": {"min": 0, "max": 60}}},
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.03,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.011, "angle": 60,
                       "tension": {"min": 0, "max": 40}}},
        {"length": {"min": 0.08, "max": 0.25}, "diameter": 0.025,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.009,
                       "tension": {"min": 0, "max": 30}}},
    ]
}


def random_configs(robot: Robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """``(count, n_sections, 3)`` configurations with s in range and |kappa| s <= pi."""
    q = np.empty((count, robot.n_sections, 3))
    for k, sec in enumerate(robot.sections):
        s = rng.uniform(*sec.length, size=count)
        kappa = rng.uniform(0, np.pi, size=count) / s
        phi = rng.uniform(-np.pi, np.pi, size=count)
        q[:, k] = np.stack([s, kappa * np.cos(phi), kappa * np.sin(phi)], axis=-1)
    return q


def _best_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _latency(fn, calls: int) -> float:
    samples = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=20000, help="configurations per batch")
    parser.add_argument("--points", type=int, default=20, help="backbone points per section")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--calls", type=int, default=2000, help="calls per latency sample")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    args = parser.parse_args(argv)

    robot = Robot.from_dict(ROBOT)
    rng = np.random.default_rng(0)
    q = random_configs(robot, args.batch, rng)
    n_eval = args.batch * robot.n_sections

    t_np = _best_time(lambda: robot.backbone(q, args.points), args.repeats)
    t_tip_np = _best_time(lambda: robot.tip_transform(q), args.repeats)

    funcs = RobotFunctions(robot)
    import casadi as ca

    qs = ca.SX.sym("q", robot.n_sections, 3)
    pts, _ = robot.backbone(qs, args.points)
    bb = ca.Function("backbone", [qs], [pts]).map(args.batch)
    q_wide = np.hstack(list(q))  # n x 3N, the layout map expects
    t_ca = _best_time(lambda: bb(q_wide), args.repeats)

    q1 = q[0]
    results = {
        "machine": platform.processor() or platform.machine(),
        "python": sys.version.split()[0],
        "batch": args.batch,
        "points_per_section": args.points,
        "sections": robot.n_sections,
        "numpy_backbone_section_evals_per_s": n_eval / t_np,
        "numpy_tip_section_evals_per_s": n_eval / t_tip_np,
        "casadi_map_backbone_section_evals_per_s": n_eval / t_ca,
        "tip_transform_numpy_latency_us": 1e6 * _latency(lambda: robot.tip_transform(q1),
                                                         args.calls),
        "tip_transform_casadi_latency_us": 1e6 * _latency(lambda: funcs.tip_pose(q1),
                                                          args.calls),
        "tip_jacobian_casadi_latency_us": 1e6 * _latency(lambda: funcs.jacobian(q1),
                                                         args.calls),
    }
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for key, value in results.items():
            print(f"{key:45s} {value:,.1f}" if isinstance(value, float) else
                  f"{key:45s} {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
