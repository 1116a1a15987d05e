"""Native kernels against the NumPy reference: time per call and per point, and how far
apart the results are.

    python benchmarks/bench_native_kernels.py [--repeat 20]

Problems: the paper's UR5 JointLine (torque limits) and a 7-joint xArm7 spline with joint
acceleration limits. For each kernel and batch size n: the reference's time per call, the
native one's, their ratio, and the native time per point; the largest difference between
the two results relative to the reference's magnitude (0 means bit for bit).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import kinoreach as kr
from kinoreach import engine
from kinoreach.model.limits import JointAccelerationLimit, JointVelocityLimit
from kinoreach.xset.candidates import accel_bounds, torque_sq_envelope

UR5_Q0 = [np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3]


def problems() -> dict[str, kr.Problem]:
    xarm = kr.robots.load("xarm7")
    lo, hi = xarm.position_limits
    wp = np.random.default_rng(7).uniform(0.4 * lo, 0.4 * hi, size=(6, xarm.nv))
    return {
        "ur5 paper line": kr.Problem(kr.robots.ur5(), kr.JointLine(UR5_Q0, np.zeros(6)),
                                     joint_velocity_limits=None),
        "xarm7 spline + accel": kr.Problem(
            xarm, kr.JointSpline(wp),
            extra_limits=[JointAccelerationLimit([5.0] * xarm.nv, [-4.0] * xarm.nv)],
                                    joint_velocity_limits=None),
    }


def best(fn: Callable[[], object], repeat: int) -> float:
    """Best wall time of ``repeat`` calls (after one warm-up), seconds."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def difference(a: object, b: object) -> float:
    """Largest |a − b| relative to max |b| over the finite entries (inf must match)."""
    worst = 0.0
    for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
        x, y = np.asarray(x), np.asarray(y)
        assert np.array_equal(np.isinf(x), np.isinf(y))
        fin = np.isfinite(y)
        if fin.any():
            scale = max(float(np.abs(y[fin]).max()), 1e-300)
            worst = max(worst, float(np.abs(x[fin] - y[fin]).max()) / scale)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    print(f"{'problem':22} {'kernel':18} {'n':>6} {'python':>10} {'native':>10} "
          f"{'ratio':>7} {'per point':>10} {'max rel diff':>13}")
    for name, pb in problems().items():
        cache = pb.dynamics_cache
        assert cache is not None
        dyn = engine.load_dynamics(cache)
        rows = pb.rows
        beta = pb.beta_floor
        vel = JointVelocityLimit(np.full(pb.robot.nv, 2.0))
        rng = np.random.default_rng(0)
        for n in (1, 100, 10000):
            s = rng.uniform(0.0, 1.0, n)
            sd = rng.uniform(0.0, 3.0, n)
            kernels: dict[str, tuple[Callable[[], object], Callable[[], object]]] = {
                "values": (lambda: cache.values(s), lambda: dyn.values(s)),
                "derivatives": (lambda: cache.derivatives(s), lambda: dyn.derivatives(s)),
                "D, A": (lambda: accel_bounds(rows.sample(cache.sample(s)), sd, rows),
                         lambda: engine.accel_bounds(dyn, s, sd, rows.tau_min, rows.tau_max,
                                                     rows.n_blocks)),
                "C_l², C_u² (7)": (
                    lambda: torque_sq_envelope(rows.sample(cache.sample(s)), rows.tau_min,
                                               rows.tau_max, beta),
                    lambda: engine.torque_sq_envelope(dyn, s, rows.tau_min, rows.tau_max,
                                                      rows.n_blocks, beta)),
                "joint velocity": (lambda: vel.upper_sq(None, None, cache.sample(s)),
                                   lambda: engine.joint_velocity_sq(dyn, s, vel.v_max)),
            }
            for kname, (ref, nat) in kernels.items():
                r_out, n_out = ref(), nat()
                if kname == "derivatives":
                    r_out = np.concatenate([r_out.M, r_out.C, r_out.g], axis=1)
                diff = difference(n_out, r_out)
                t_ref, t_nat = best(ref, args.repeat), best(nat, args.repeat)
                print(f"{name:22} {kname:18} {n:6d} {t_ref * 1e6:8.1f}µs {t_nat * 1e6:8.1f}µs "
                      f"{t_ref / t_nat:6.1f}x {t_nat / n * 1e9:8.1f}ns {diff:13.1e}")


if __name__ == "__main__":
    main()
