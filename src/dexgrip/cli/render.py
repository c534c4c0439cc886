"""``dexgrip render``: an MP4 or GIF of a skill (hand-coded or learned) or a high-level policy."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import gymnasium as gym

from dexgrip.cli._common import CliError, echo, positive_int, seed_int, skill_name
from dexgrip.constants import MS_PER_S, VIDEO_SIZE

# the layers below are imported inside the commands: startup time (see dexgrip.cli)


EPILOG = """examples:
  dexgrip render --skill rotate_right --steps 40 --out rr.mp4     # hand-coded gait
  dexgrip render --skill lift --agent runs/x/skills/lift.npz --out lift.gif
  dexgrip render --run runs/x --out orient.mp4                    # the learned high level
needs an OpenGL context: MUJOCO_GL=egl is set unless you set MUJOCO_GL yourself.
"""


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render",
        help="MP4/GIF of a hand-coded or learned skill, or of a high-level policy",
        description="Render one episode offscreen (MuJoCo renderer, one frame per control "
        "period) and write it with imageio (.mp4 needs imageio-ffmpeg; .gif always works).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--skill", type=skill_name, default=None, help="render this skill")
    what.add_argument("--run", type=Path, default=None, help="high-level policy of a run folder")
    what.add_argument("--options", type=Path, default=None, help="options folder (+ --agent)")
    p.add_argument("--agent", type=Path, default=None, help="agent file (default: hand-coded)")
    p.add_argument("--out", type=Path, required=True, help="output file, .mp4 or .gif")
    p.add_argument("--steps", type=positive_int, default=40, help="skill actions (skill mode)")
    p.add_argument(
        "--max-options", type=positive_int, default=50, help="high-level actions at most"
    )
    p.add_argument("--start", choices=("rest", "grasp"), default=None, help="start posture")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the start")
    p.add_argument("--width", type=positive_int, default=VIDEO_SIZE[0], help="pixels")
    p.add_argument("--height", type=positive_int, default=VIDEO_SIZE[1], help="pixels")
    p.add_argument("--camera", default=None, help="a camera of the scene (default: free)")
    p.add_argument("--fps", type=positive_int, default=None, help="default: 1 / control period")
    p.add_argument("--force", action="store_true", help="overwrite --out")
    p.set_defaults(func=cmd_render)


def _recording_backend(width: int, height: int, camera: str | None) -> Any:
    from dexgrip.backends import MujocoBackend

    class RecordingBackend(MujocoBackend):
        """MujocoBackend that renders a frame after every control period."""

        def __init__(self) -> None:
            self.frames: list[Any] = []
            self.recording = False
            super().__init__()

        def advance(self) -> Any:
            state = super().advance()
            if self.recording:
                self.frames.append(self.render(width, height, camera))
            return state

    return RecordingBackend()


def cmd_render(args: argparse.Namespace) -> int:
    """Render and write the video."""
    suffix = args.out.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise CliError(f"--out {args.out}: use a .mp4 or .gif file name")
    if args.out.exists() and not args.force:
        raise CliError(f"{args.out} exists; use --force to overwrite it or another --out")
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise CliError('render needs imageio: pip install "dexgrip[video]"') from None
    backend = _recording_backend(args.width, args.height, args.camera)
    try:
        if args.skill is not None:
            info = _skill_episode(args, backend)
        else:
            info = _orient_episode(args, backend)
        frames = backend.frames
        fps = args.fps or max(1, round(1.0 / backend.control_period))
    finally:
        backend.close()
    if not frames:
        raise CliError("no frames were rendered (episode ended at once)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(f".{args.out.stem}.tmp{suffix}")
    try:
        if suffix == ".gif":
            imageio.mimsave(tmp, frames, duration=MS_PER_S / fps, loop=0)  # ms per frame
        else:
            try:
                imageio.mimsave(tmp, frames, fps=fps, macro_block_size=1)
            except (ImportError, ValueError, RuntimeError) as exc:
                raise CliError(
                    f"cannot write MP4 ({exc}); pip install imageio-ffmpeg, or use a .gif"
                ) from None
        tmp.replace(args.out)
    finally:
        tmp.unlink(missing_ok=True)
    echo(f"{args.out}: {len(frames)} frames at {fps} fps; {info}")
    return 0


def _skill_episode(args: argparse.Namespace, backend: Any) -> str:

    from dexgrip.cli._common import load_skill_policy
    from dexgrip.envs.observations import agent_observation

    policy, mode = load_skill_policy(args.agent, args.skill)
    env = gym.make("dexgrip/Skill-v0", skill=args.skill, backend=backend)
    try:
        opts = {"posture": args.start} if args.start else None
        obs, info = env.reset(seed=args.seed, options=opts)
        obs = agent_observation(obs, info, mode)
        if hasattr(policy, "reset"):
            policy.reset()
        backend.recording = True
        backend.frames.append(backend.render(args.width, args.height, args.camera))
        turned, steps, info = 0.0, 0, {}
        for _ in range(args.steps):
            obs, _, term, trunc, info = env.step(policy.act(obs, greedy=True))
            obs = agent_observation(obs, info, mode)
            turned += float(info.get("angle_change", 0.0))
            steps += 1
            if term or trunc:
                break
    finally:
        env.close()
    return f"{args.skill}: {steps} actions, {turned:.1f} deg turned, dropped={info.get('dropped')}"


def _orient_episode(args: argparse.Namespace, backend: Any) -> str:
    from dexgrip.cli.evaluate import open_policy
    from dexgrip.training.hierarchical import run_orient_episode

    env, agent, _, _ = open_policy(
        args.run,
        args.options,
        args.agent,
        args.start,
        backend=backend,
        max_episode_steps=args.max_options,
    )
    try:
        # frames start after the reset: record from the first option on
        backend.recording = True
        _, n, info = run_orient_episode(env, agent, learn=False, seed=args.seed)
    finally:
        env.close()
    return (
        f"{n} high-level / {info['low_level_steps']} low-level actions, "
        f"success={info['success']}, drops={info['drops']}"
    )
