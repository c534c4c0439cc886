"""CAN path figures: round trips over the virtual bus, skill-env actions/s over CAN vs direct.

    python benchmarks/bench_can.py [--cycles 2000] [--repeats 5] [--steps 400]
    python benchmarks/bench_can.py --soak 3000     # fault-injection soak only

1. raw: one 8-byte frame out, an echo back (a bare responder thread, no codec): the floor of
   python-can's virtual bus.
2. cycle: ``CanBackend.command`` + ``advance`` against a lock-step ``SimulatedController`` on the
   kinematic ``ToyGripper`` (4 command frames out, a 9-frame burst back, cantools both ways):
   control cycles/s and latency per cycle.
3. env: ``dexgrip/Skill-v0`` (rotate_right, random actions) on ``MujocoBackend`` directly and
   over CAN (SimulatedController running the same MujocoBackend physics): actions/s.
4. bus load per 0.2 s control cycle at 500 kbit/s and 1 Mbit/s, worst-case bit stuffing.
5. ``--soak N``: N control cycles with random faults (``testing.soak``): per fault the count and
   the longest time to detect; mismatched outcomes, targets outside the limits, threads left.

Each figure is the median of ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time

import can
import gymnasium as gym
import numpy as np

import dexgrip  # noqa: F401  (registers the envs)
from dexgrip.backends import MujocoBackend
from dexgrip.backends.can import CanBackend, SimulatedController, sim_settings
from dexgrip.backends.can.protocol import Codec, bits_per_cycle
from dexgrip.backends.can.testing import ToyGripper, unique_channel


def raw_round_trips(n: int) -> list[float]:
    """Latencies (s) of ``n`` frame/echo round trips on the virtual bus."""
    channel = unique_channel("bench-raw")
    stop = threading.Event()
    with (
        can.Bus(interface="virtual", channel=channel) as pc,
        can.Bus(interface="virtual", channel=channel) as echo,
    ):

        def responder() -> None:
            while not stop.is_set():
                msg = echo.recv(timeout=0.05)
                if msg is not None:
                    echo.send(
                        can.Message(arbitration_id=0x181, data=msg.data, is_extended_id=False)
                    )

        thread = threading.Thread(target=responder, daemon=True)
        thread.start()
        out = []
        msg = can.Message(arbitration_id=0x201, data=bytes(8), is_extended_id=False)
        for _ in range(n):
            t = time.perf_counter()
            pc.send(msg)
            if pc.recv(timeout=1.0) is None:
                raise RuntimeError("no echo")
            out.append(time.perf_counter() - t)
        stop.set()
        thread.join()
    return out


def cycle_latencies(n: int) -> list[float]:
    """Latencies (s) of ``n`` command + advance cycles, CanBackend against the toy controller."""
    channel = unique_channel("bench-cycle")
    out = []
    with SimulatedController(ToyGripper(), interface="virtual", channel=channel):
        with CanBackend("virtual", channel) as be:
            s = be.reset("grasp")
            base = s.actor_targets
            for i in range(n):
                t = time.perf_counter()
                be.command(base + 0.02 * np.sin(i))
                be.advance()
                out.append(time.perf_counter() - t)
    return out


def env_actions_per_s(env: gym.Env, steps: int, seed: int) -> float:
    """Random-action steps per wall second (resets excluded from the timing)."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    elapsed = 0.0
    done = 0
    while done < steps:
        a = int(rng.integers(49))
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        elapsed += time.perf_counter() - t
        done += 1
        if term or trunc:
            env.reset()
    return steps / elapsed


def env_figures(steps: int, repeats: int) -> tuple[list[float], list[float]]:
    direct_rates, can_rates = [], []
    direct = gym.make("dexgrip/Skill-v0", skill="rotate_right")
    physics = MujocoBackend()
    settings = sim_settings(physics)
    channel = unique_channel("bench-env")
    with SimulatedController(physics, interface="virtual", channel=channel, own_backend=True):
        with CanBackend("virtual", channel, **settings) as be:
            over_can = gym.make("dexgrip/Skill-v0", skill="rotate_right", backend=be)
            for r in range(repeats):
                direct_rates.append(env_actions_per_s(direct, steps, seed=r))
                can_rates.append(env_actions_per_s(over_can, steps, seed=r))
            over_can.close()
    direct.close()
    return direct_rates, can_rates


def ms(values: list[float], q: float) -> float:
    return 1e3 * float(np.quantile(values, q))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000, help="round trips per run")
    parser.add_argument("--repeats", type=int, default=5, help="runs; medians are reported")
    parser.add_argument("--steps", type=int, default=400, help="env steps per run")
    parser.add_argument("--soak", type=int, default=None, help="run only a soak of N cycles")
    args = parser.parse_args()
    if args.soak is not None:
        from dexgrip.backends.can.testing import soak

        start = time.perf_counter()
        r = soak(args.soak, seed=0, fault_rate=0.1)
        print(f"soak: {r['cycles']} cycles in {time.perf_counter() - start:.1f} s")
        for key, n in sorted(r["counts"].items()):
            t = r["detect_s"].get(key)
            print(f"  {key:<22} {n:4d} x  detect <= {'-' if t is None else f'{t * 1e3:.0f} ms'}")
        print(
            f"mismatches {r['mismatches']}, outside limits {len(r['outside_limits'])} of "
            f"{r['command_frames']} command frames, threads left {r['threads_left']}"
        )
        return

    raw_runs = [raw_round_trips(args.cycles) for _ in range(args.repeats)]
    rates = [len(r) / sum(r) for r in raw_runs]
    print(
        f"raw virtual-bus round trips: {statistics.median(rates):,.0f} /s, latency median "
        f"{statistics.median(ms(r, 0.5) for r in raw_runs):.3f} ms, p99 "
        f"{statistics.median(ms(r, 0.99) for r in raw_runs):.3f} ms"
    )

    cyc_runs = [cycle_latencies(args.cycles) for _ in range(args.repeats)]
    rates = [len(r) / sum(r) for r in cyc_runs]
    print(
        f"CanBackend command/feedback cycles (toy physics, lock-step): "
        f"{statistics.median(rates):,.0f} /s, latency median "
        f"{statistics.median(ms(r, 0.5) for r in cyc_runs):.3f} ms, p99 "
        f"{statistics.median(ms(r, 0.99) for r in cyc_runs):.3f} ms"
    )

    direct, over_can = env_figures(args.steps, args.repeats)
    d, c = statistics.median(direct), statistics.median(over_can)
    print(
        f"Skill-v0 rotate_right actions/s: direct {d:,.0f}, over CAN {c:,.0f} "
        f"(CAN adds {1e3 * (1 / c - 1 / d):.2f} ms per action; hardware: ~2 actions/s)"
    )

    codec = Codec()
    print("bus load per 0.2 s control cycle (worst-case stuffing):")
    for label, rate, imu in (
        ("hardware: 50 Hz feedback, IMU over Bluetooth", 50.0, False),
        ("simulated: 50 Hz feedback + IMU frames", 50.0, True),
    ):
        b = bits_per_cycle(codec, 0.2, rate, imu)
        loads = "  ".join(
            f"{b['total'] / 0.2 / br:6.2%} at {br / 1e3:.0f} kbit/s" for br in (500e3, 1e6)
        )
        print(f"  {label:<46} {b['total']:6d} bits  {loads}")


if __name__ == "__main__":
    main()
