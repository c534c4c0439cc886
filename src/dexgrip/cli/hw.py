"""``dexgrip hw``: the gripper over CAN - check, jog, run a policy, conformance, sim controller.

``check``, ``jog``, ``run`` and ``conformance`` talk to a CECX controller (or the
:class:`SimulatedController`) through :class:`~dexgrip.backends.can.CanBackend`. ``--sim``
starts a simulated controller (MuJoCo physics) in this process on a private virtual bus, to try
the commands without hardware. ``sim-controller`` serves one on a CAN channel; ``decode`` prints
a recorded session; ``postures`` and ``fault-table`` print (or write) the generated tables of
``docs/can_protocol.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import logging
import math
import os
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from dexgrip._atomic import replace_marked
from dexgrip.cli._common import (
    CliError,
    configure_logging,
    echo,
    positive_int,
    seed_int,
    skill_name,
)
from dexgrip.constants import (
    ACTOR_NAMES,
    ACTORS_PER_FINGER,
    DEFAULT_SCENE,
    MM_PER_M,
    N_FINGERS,
    actor_index,
)

# the layers below are imported inside the commands: startup time (see dexgrip.cli)

EPILOG = """examples:
  dexgrip hw check --interface socketcan --channel can0
  dexgrip hw check --sim                                  # no hardware: simulated controller
  dexgrip hw jog --interface socketcan --channel can0 --finger 2 --actor bend --deg 5
  dexgrip hw run --interface socketcan --channel can0 --imu-serial /dev/ttyUSB0 --run runs/x
  dexgrip hw conformance --interface socketcan --channel can0   # judge a controller program
  dexgrip hw sim-controller --interface socketcan --channel vcan0 --time-scale 1
  dexgrip hw decode run.blf --limit 20                    # a recorded session, decoded
  dexgrip hw postures --write docs/can_protocol.md        # regenerate the contract's tables
  dexgrip hw fault-table --write docs/can_protocol.md
"""


#: Largest ``hw jog --deg``, degrees: a jog is a small test move, not a way around the limits.
JOG_MAX_DEG = 10.0

_SIM_IDS = itertools.count()


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "hw",
        help="the gripper over CAN: check, jog, run a policy, conformance, simulated controller, "
        "session logs, the contract's tables",
        description="Drive the real gripper's CECX controller over CAN (python-can), or a "
        "simulated controller behind the same contract; check, jog, run a policy, test "
        "conformance, decode session logs and write the contract's tables.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    hw = p.add_subparsers(dest="hw_command", required=True, metavar="HW_COMMAND")

    c = hw.add_parser("check", help="connect, reset to a posture, print one reading")
    _bus_flags(c)
    c.add_argument("--posture", default="rest", help="posture to reset to (rest, grasp)")
    c.set_defaults(func=cmd_check)

    j = hw.add_parser("jog", help="move one actor by a few degrees and read it back")
    _bus_flags(j)
    j.add_argument("--finger", type=int, choices=(1, 2, 3, 4), required=True, help="finger 1-4")
    j.add_argument(
        "--actor", choices=("lateral", "swing", "bend"), required=True, help="actor 1, 2 or 3"
    )
    j.add_argument(
        "--deg",
        type=float,
        required=True,
        help=f"change of the target, degrees (at most +-{JOG_MAX_DEG:g})",
    )
    j.add_argument("--periods", type=positive_int, default=5, help="control periods to hold")
    j.add_argument("--posture", default="rest", help="posture to start from")
    j.set_defaults(func=cmd_jog)

    r = hw.add_parser("run", help="run a trained (or hand-coded) policy on the gripper")
    _bus_flags(r)
    what = r.add_mutually_exclusive_group(required=True)
    what.add_argument("--run", type=Path, default=None, help="high-level policy of a run")
    what.add_argument("--options", type=Path, default=None, help="options folder (+ --agent)")
    what.add_argument("--skill", type=skill_name, default=None, help="one skill only")
    r.add_argument("--agent", type=Path, default=None, help="agent file (skill: hand-coded)")
    r.add_argument("--episodes", type=positive_int, default=1, help="episodes (default 1)")
    r.add_argument("--steps", type=positive_int, default=40, help="skill actions (--skill)")
    r.add_argument("--max-options", type=positive_int, default=50, help="high-level actions")
    r.add_argument("--seed", type=seed_int, default=0, help="seed (orientation asked of a sim)")
    r.set_defaults(func=cmd_run)

    k = hw.add_parser(
        "conformance",
        help="judge a controller program against the CAN contract, clause by clause",
        description="Run a scripted session against the controller on the bus and report, per "
        "clause of docs/can_protocol.md, pass / fail (with the frames that show it) / skip. "
        "Commands only the contract's postures and the measured positions (+ at most 0.02 rad).",
    )
    k.add_argument("--interface", default=None, help="python-can interface, e.g. socketcan")
    k.add_argument("--channel", default=None, help="channel, e.g. can0")
    k.add_argument("--bitrate", type=int, default=500_000, help="bit/s (>= 500000)")
    k.add_argument(
        "--operator", action="store_true", help="prompt a person to press and reset the stop button"
    )
    k.add_argument(
        "--sim", action="store_true", help="judge the simulated controller (private virtual bus)"
    )
    k.set_defaults(func=cmd_conformance)

    s = hw.add_parser(
        "sim-controller",
        help="serve the simulated controller on a CAN channel",
        description="CECX controller stand-in: the MuJoCo gripper behind the dexgrip CAN "
        "contract, served until interrupted (or --duration s).",
    )
    s.add_argument("--interface", required=True, help="python-can interface (socketcan, ...)")
    s.add_argument("--channel", required=True, help="channel (e.g. vcan0)")
    s.add_argument("--bitrate", type=int, default=None, help="bit/s (real interfaces)")
    clock = s.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true", help="advance only on commands (default)")
    clock.add_argument(
        "--time-scale",
        type=float,
        default=None,
        help="wall s per controller s: 1 = real time, 20 = 20x slower than real time",
    )
    s.add_argument(
        "--physics",
        choices=("mujoco", "toy"),
        default="mujoco",
        help="mujoco: the MuJoCo gripper; toy: a kinematic stand-in (no MuJoCo, for smoke tests)",
    )
    s.add_argument("--scene", default=None, help="MuJoCo scene (upright, top_mounted)")
    s.add_argument("--duration", type=float, default=None, help="stop after this many s")
    s.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also log the controller's debug records (ignored frames, failed sends)",
    )
    s.set_defaults(func=cmd_sim_controller)

    d = hw.add_parser("decode", help="print a recorded CAN session (.blf, .asc) decoded")
    d.add_argument("log", type=Path, help=".blf or .asc file")
    d.add_argument("--limit", type=int, default=None, help="print at most this many frames")
    d.set_defaults(func=cmd_decode)

    t = hw.add_parser(
        "postures",
        help="the contract's posture table, read from the model's keyframes",
        description="Print the posture table (or replace it in DOC between its markers, e.g. "
        "--write docs/can_protocol.md).",
    )
    t.add_argument("--scene", default=DEFAULT_SCENE, help=f"model scene ({DEFAULT_SCENE})")
    t.add_argument("--write", default=None, metavar="DOC", help="replace the table in DOC")
    t.set_defaults(func=cmd_postures)

    f = hw.add_parser(
        "fault-table",
        help="the contract's fault table, generated from the code",
        description="Print the fault table (or replace it in DOC between its markers, e.g. "
        "--write docs/can_protocol.md).",
    )
    f.add_argument("--write", default=None, metavar="DOC", help="replace the table in DOC")
    f.set_defaults(func=cmd_fault_table)


def _bus_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("connection")
    g.add_argument("--interface", default=None, help="python-can interface, e.g. socketcan")
    g.add_argument("--channel", default=None, help="channel, e.g. can0")
    g.add_argument("--bitrate", type=int, default=500_000, help="bit/s (>= 500000)")
    imu = g.add_mutually_exclusive_group()
    imu.add_argument("--imu-serial", default=None, metavar="PORT", help="IMU on a serial port")
    imu.add_argument(
        "--no-imu", action="store_true", help="run without an IMU (orientation reads NaN)"
    )
    g.add_argument("--control-period", type=float, default=None, help="s per control period")
    g.add_argument(
        "--sim", action="store_true", help="start a simulated controller here (virtual bus)"
    )


@contextlib.contextmanager
def open_backend(args: argparse.Namespace) -> Iterator[Any]:
    """A connected :class:`CanBackend` (and a simulated controller with ``--sim``)."""
    from dexgrip.backends.can import CanBackend

    kw: dict[str, Any] = {}
    if args.control_period is not None:
        kw["control_period"] = args.control_period
    if args.imu_serial is not None:
        from dexgrip.backends.can import SerialImu

        kw["imu"] = SerialImu(args.imu_serial)
    elif getattr(args, "no_imu", False):
        from dexgrip.backends.can import NoImu

        kw["imu"] = NoImu()
        kw["require_imu"] = False
    with contextlib.ExitStack() as stack:
        if args.sim:
            if args.interface not in (None, "virtual"):
                raise CliError("--sim runs on a private virtual bus; drop --interface/--channel")
            from dexgrip.backends import MujocoBackend
            from dexgrip.backends.can import SimulatedController, sim_settings

            physics = MujocoBackend()
            kw.update(sim_settings(physics))
            channel = f"dexgrip-sim-{os.getpid()}-{next(_SIM_IDS)}"
            stack.enter_context(
                SimulatedController(physics, interface="virtual", channel=channel, own_backend=True)
            )
            backend = CanBackend("virtual", channel, bitrate=None, **kw)
        else:
            if args.interface is None or args.channel is None:
                raise CliError(
                    "give --interface and --channel (e.g. --interface socketcan --channel can0), "
                    "or --sim to try it without hardware"
                )
            backend = CanBackend(args.interface, args.channel, bitrate=args.bitrate, **kw)
        stack.enter_context(backend)
        yield backend


def _describe(state: Any) -> list[str]:

    deg = [math.degrees(v) for v in state.actor_positions]
    lines = [f"height {state.ball_height * MM_PER_M:.1f} mm (IR sensor)"]
    if all(math.isfinite(v) for v in state.ball_euler):
        r, p, y = (math.degrees(v) for v in state.ball_euler)
        lines.append(f"IMU roll {r:.1f} pitch {p:.1f} yaw {y:.1f} deg")
    else:
        lines.append("IMU: none")
    if state.faults:
        from dexgrip.backends.can.protocol import Fault

        faults = "+".join(f.name for f in Fault if f.name and state.faults & f)
        lines.append(f"controller faults: {faults}")
    for f in range(N_FINGERS):
        span = slice(ACTORS_PER_FINGER * f, ACTORS_PER_FINGER * (f + 1))
        cells = ", ".join(
            f"{n.split('_')[1]} {d:6.1f}" for n, d in zip(ACTOR_NAMES[span], deg[span], strict=True)
        )
        lines.append(f"finger {f + 1}: {cells} deg")
    return lines


def _plan(be: Any, posture: str) -> str:
    targets = be.posture_targets(posture)
    where = (
        ""
        if targets is None
        else " (" + ", ".join(f"{math.degrees(v):.0f}" for v in targets[:3]) + " deg on finger 1, "
        "the same on 2-4)"
    )
    return (
        f"will move: reset to {posture!r}{where}, then activate holding it, one control period, "
        "then Mode=IDLE (the gripper holds)"
    )


def cmd_check(args: argparse.Namespace) -> int:
    """Connect, say what will move, reset, print a reading and the link statistics."""
    with open_backend(args) as be:
        echo(f"connected: {be.channel_info}, control period {be.control_period} s")
        echo(_plan(be, args.posture))
        state = be.reset(args.posture)
        state = be.advance()
        for line in _describe(state):
            echo(line)
        echo(f"frames: {dict(be.stats)}")
        be.deactivate()
    echo("check ok")
    return 0


def cmd_jog(args: argparse.Namespace) -> int:
    """Move one actor's target by ``--deg`` and hold it for ``--periods``."""

    if not math.isfinite(args.deg) or abs(args.deg) > JOG_MAX_DEG:
        raise CliError(
            f"--deg {args.deg:g} is beyond the jog limit of +-{JOG_MAX_DEG:g} deg; jog in "
            "smaller steps"
        )
    i = actor_index(args.finger, args.actor)
    with open_backend(args) as be:
        echo(
            f"will move: reset to {args.posture!r}, then finger {args.finger} {args.actor} by "
            f"{args.deg:g} deg for {args.periods} control periods, then Mode=IDLE"
        )
        state = be.reset(args.posture)
        targets = np.array(state.actor_targets, dtype=np.float64)
        before = math.degrees(state.actor_positions[i])
        targets[i] += math.radians(args.deg)
        sent = be.command(targets)
        for _ in range(args.periods):
            state = be.advance()
        after = math.degrees(state.actor_positions[i])
        echo(
            f"finger {args.finger} {args.actor}: target {math.degrees(sent[i]):.1f} deg "
            f"(asked {math.degrees(targets[i]):.1f}), measured {before:.1f} -> {after:.1f} deg"
        )
        be.deactivate()
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """Run a policy on the gripper (greedy, no learning)."""

    # a bad agent or options file fails before the bus is opened
    if args.skill is not None:
        from dexgrip.cli._common import load_skill_policy

        policy, mode = load_skill_policy(args.agent, args.skill)
    else:
        from dexgrip.cli.evaluate import load_policy, make_policy_env

        option_set, agent, orient, _, _ = load_policy(args.run, args.options, args.agent)
    with open_backend(args) as be:
        if args.skill is not None:
            from dexgrip.envs.observations import agent_observation

            env = gym.make("dexgrip/Skill-v0", skill=args.skill, backend=be)
            try:
                for ep in range(args.episodes):
                    obs, info = env.reset(seed=args.seed + ep)
                    obs = agent_observation(obs, info, mode)
                    if hasattr(policy, "reset"):
                        policy.reset()
                    turned, n, info = 0.0, 0, {}
                    for _ in range(args.steps):
                        obs, _, term, trunc, info = env.step(policy.act(obs, greedy=True))
                        obs = agent_observation(obs, info, mode)
                        turned += float(info.get("angle_change", 0.0))
                        n += 1
                        if term or trunc:
                            break
                    echo(
                        f"episode {ep}: {n} actions, {turned:.1f} deg, "
                        f"dropped={info.get('dropped')}"
                    )
            finally:
                env.close()
            return 0
        from dexgrip.training.hierarchical import run_orient_episode

        env = make_policy_env(option_set, orient, backend=be, max_episode_steps=args.max_options)
        try:
            for ep in range(args.episodes):
                _, n, info = run_orient_episode(env, agent, learn=False, seed=args.seed + ep)
                echo(
                    f"episode {ep}: {n} high-level / {info['low_level_steps']} low-level "
                    f"actions, success={info['success']}, drops={info['drops']}"
                )
        finally:
            env.close()
    return 0


def cmd_conformance(args: argparse.Namespace) -> int:
    """Judge the controller on the bus against the contract; exit 1 when a clause fails."""
    import can

    from dexgrip.backends.can.backend import _open_bus
    from dexgrip.backends.can.conformance import report, run_conformance

    def ask(instruction: str) -> None:
        input(f"operator: {instruction}, then press Enter ")

    prompt: Callable[[str], None] | None = ask if args.operator else None
    with contextlib.ExitStack() as stack:
        if args.sim:
            if args.interface not in (None, "virtual"):
                raise CliError("--sim runs on a private virtual bus; drop --interface/--channel")
            from dexgrip.backends import MujocoBackend
            from dexgrip.backends.can import SimulatedController

            channel = f"dexgrip-conformance-{os.getpid()}-{next(_SIM_IDS)}"
            ctl = stack.enter_context(
                SimulatedController(
                    MujocoBackend(), interface="virtual", channel=channel, own_backend=True
                )
            )
            bus: can.BusABC = can.Bus(interface="virtual", channel=channel)

            def button(instruction: str) -> None:  # the simulated stop button
                if "press" in instruction:
                    ctl.trigger_emergency_stop()
                else:
                    ctl.reset_local_stop()

            prompt = button
        else:
            if args.interface is None or args.channel is None:
                raise CliError(
                    "give --interface and --channel (e.g. --interface socketcan --channel can0), "
                    "or --sim to judge the simulated controller"
                )
            bus = _open_bus(args.interface, args.channel, args.bitrate, None)
        stack.callback(bus.shutdown)
        echo(f"conformance of the controller on {bus.channel_info} (takes about 10 s)")
        clauses = run_conformance(bus, operator=prompt)
        echo(report(clauses))
    return 1 if any(c.passed is False for c in clauses) else 0


def cmd_sim_controller(args: argparse.Namespace) -> int:
    """Serve a simulated gripper on a CAN channel until interrupted (or ``--duration`` s)."""

    from dexgrip.backends.base import Backend
    from dexgrip.backends.can import SimulatedController

    configure_logging(logging.DEBUG if args.verbose else logging.WARNING)
    backend: Backend
    if args.physics == "toy":
        from dexgrip.backends.can.testing import ToyGripper

        backend = ToyGripper()
    else:
        from dexgrip.backends import MujocoBackend

        backend = MujocoBackend() if args.scene is None else MujocoBackend(scene=args.scene)
    controller = SimulatedController(
        backend,
        interface=args.interface,
        channel=args.channel,
        bitrate=args.bitrate,
        time_scale=args.time_scale,
        own_backend=True,
    )
    done = threading.Event()
    with controller:
        clock = "lock-step" if args.time_scale is None else f"time scale {args.time_scale}"
        echo(f"simulated controller on {args.interface}:{args.channel} ({clock})")
        try:
            done.wait(args.duration)
        except KeyboardInterrupt:
            pass
    return 0 if controller.error is None else 1


def cmd_decode(args: argparse.Namespace) -> int:
    """Print a decoded session log, one frame a line, then the number of frames."""
    from dexgrip.backends.can.recording import read_session

    rows = read_session(args.log)
    for row in rows[: args.limit]:
        sig = " ".join(f"{k}={v:g}" for k, v in row.signals.items())
        echo(
            f"{row.timestamp:.6f} {'rx' if row.is_rx else 'tx'} 0x{row.frame_id:03X} "
            f"{row.name:<20} {sig}"
        )
    echo(f"{len(rows)} frames")
    return 0


def _print_or_write(table: str, doc: str | None, begin: str, end: str) -> int:
    if doc is None:
        echo(table)
        return 0

    replace_marked(doc, begin, end, table)
    return 0


def cmd_postures(args: argparse.Namespace) -> int:
    """Print the posture table (paste it between the markers in docs/can_protocol.md)."""
    from dexgrip.backends.can import postures

    table = postures.markdown_table(postures.model_postures(args.scene))
    return _print_or_write(table, args.write, postures.TABLE_BEGIN, postures.TABLE_END)


def cmd_fault_table(args: argparse.Namespace) -> int:
    """Print the fault table, or replace it in a doc (``--write docs/can_protocol.md``)."""
    from dexgrip.backends.can import safety

    return _print_or_write(
        safety.markdown_table(), args.write, safety.TABLE_BEGIN, safety.TABLE_END
    )
