"""Physics throughput of each scene: raw mj_step rate and simulated-time / wall-time factor.

    python benchmarks/bench_physics.py [--seconds 2] [--repeats 5] [--slices 10]

Prints the median of several runs. In each run the raw ``mj_step`` rate and the backend rate
(command + advance + read of a GripperState) are measured in alternating slices of
``seconds / slices``, each from the ``grasp`` keyframe, so that a change in the machine's load
hits both alike.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco

from dexgrip.backends import MujocoBackend
from dexgrip.constants import SCENES


def raw_slice(backend: MujocoBackend, seconds: float) -> tuple[int, float]:
    """(physics steps, wall s) of bare ``mj_step`` calls from the ``grasp`` keyframe."""
    m, d = backend.model, backend.data
    backend.reset("grasp")
    n = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        mujoco.mj_step(m, d, nstep=backend.substeps)
        n += backend.substeps
    return n, time.perf_counter() - start


def backend_slice(backend: MujocoBackend, seconds: float) -> tuple[int, float]:
    """(control periods, wall s) of the backend holding the ``grasp`` keyframe's targets."""
    targets = backend.reset("grasp").actor_targets
    n = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        backend.command(targets)
        backend.advance()
        n += 1
    return n, time.perf_counter() - start


def one_run(backend: MujocoBackend, seconds: float, slices: int) -> tuple[float, float]:
    """(raw mj_step/s, backend periods/s), measured in alternating slices."""
    raw_n = raw_t = per_n = per_t = 0.0
    for _ in range(slices):
        n, t = raw_slice(backend, seconds / slices)
        raw_n, raw_t = raw_n + n, raw_t + t
        n, t = backend_slice(backend, seconds / slices)
        per_n, per_t = per_n + n, per_t + t
    return raw_n / raw_t, per_n / per_t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per side per run")
    parser.add_argument("--repeats", type=int, default=5, help="runs; the median is printed")
    parser.add_argument("--slices", type=int, default=10, help="alternations per run")
    args = parser.parse_args()
    if not args.seconds > 0 or args.repeats < 1 or args.slices < 1:
        parser.error("--seconds must be > 0, --repeats and --slices >= 1")
    print(f"mujoco {mujoco.__version__}; medians of {args.repeats} runs of 2 x {args.seconds} s")
    print(f"{'scene':<12} {'mj_step/s':>10} {'sim/wall':>9} {'periods/s':>10} {'efficiency':>10}")
    for scene in SCENES:
        with MujocoBackend(scene) as b:
            runs = [one_run(b, args.seconds, args.slices) for _ in range(args.repeats)]
            steps = statistics.median(r[0] for r in runs)
            periods = statistics.median(r[1] for r in runs)
            factor = steps * b.model.opt.timestep
            efficiency = statistics.median(r[1] * b.substeps / r[0] for r in runs)
            print(
                f"{scene:<12} {steps:>10.0f} {factor:>8.0f}x {periods:>10.1f} {efficiency:>10.3f}"
            )


if __name__ == "__main__":
    main()
