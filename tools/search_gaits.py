"""Search closed finger-pair cycles for the hand-coded tilt or twist gaits (docs/skills.md).

python tools/search_gaits.py tilt|twist [--screen 2000] [--finalists 20] [--tasks 60] [--seed 0]
python tools/search_gaits.py tilt --axis y   # the y tilts alone (pair roles swapped)
python tools/search_gaits.py start [--screen 16129]   # a start cycle for the tilts

Stage 1 plays each candidate cycle alone (``rotate_x_neg`` for tilts, ``rotate_left`` for
twists; two starts, 48 actions) and keeps those that never dropped the ball, ranked by degrees
per action. Stage 2 runs the fastest ``--finalists`` as all four tilts (or both twists, the
mirror images) inside the high-level task, with the hand-coded high-level policy
(``QuadrantRulePolicy``) and the current gaits for the other skills, on ``--tasks`` random
starts, and prints success, drops per task and the median low-level actions. Pick by stage 2:
in isolation the fastest cycles often drop the ball once other skills have moved it.

Candidates: a tilt cycle is pair 1's release-shift-grip-carry cycle (6, 1, 5, 2), optionally
with a two-level stroke, paired with every net-zero sequence of pair-2 swings and bends; a
twist cycle gives both pairs a release-turn-grip-twist cycle with one- or two-level strokes
and pauses, in every phase. Stage 1 samples ``--screen`` of them (seeded; that is all 1,864
tilt candidates and 2,000 of the 25,814 twists). ``--axis y`` searches the y tilts on their
own (``rotate_y_neg``, the same candidates with the pairs' roles swapped; stage 2 keeps the
x tilts), since the model's y tilts are slower than its x tilts with the derived cycle.

``--ensemble N`` scores every candidate on N grippers drawn from the default
``dexgrip.backends.PhysicsRanges`` (the same N for every candidate) instead of the nominal
model: stage 1 ranks by the mean minus ``--spread`` standard deviations of the degrees per
action over the N grippers and drops a candidate that dropped the ball on any of them; stage 2
runs the task on randomised grippers with the ``realistic`` sensors.

``start`` searches a *start cycle* for the tilts: a closed 4-action cycle played once before
the current cycle, since a tilt's first cycle turns the ball little (``tools/measure_gaits.py
--cycles``). Candidates: every pair of closed 4-move words (16,129). Stage 1 plays start cycle
+ one cycle of ``rotate_x_neg`` right after the lift and after three ``rotate_y_neg`` cycles and
ranks by the smaller turn of the two; stage 2 runs the finalists as the start of all four tilts.
"""

from __future__ import annotations

import argparse
import itertools
from collections.abc import Iterator
from multiprocessing import Pool

import numpy as np

import dexgrip.envs.scripted as scripted
from dexgrip.envs.actions import pair_to_action
from dexgrip.envs.skill_env import SkillEnv

Cycle = tuple[tuple[int, int], ...]


def _with_pauses(base: list[int], length: int) -> Iterator[tuple[int, ...]]:
    for pauses in itertools.combinations(range(length), length - len(base)):
        moves = iter(base)
        yield tuple(7 if t in pauses else next(moves) for t in range(length))


def tilt_candidates() -> list[Cycle]:
    """Pair 1 rolls (x tilt); pair 2 holds with any net-zero swings and bends."""
    pair1 = [(6, 1, 5, 2), (6, 1, 1, 5, 2, 2), (6, 1, 5, 2, 2, 1), (6, 6, 1, 5, 5, 2)]
    out = []
    for p1 in pair1:
        for p2 in itertools.product((3, 4, 5, 6, 7), repeat=len(p1)):
            if scripted.undoes_itself(p2) and p2.count(7) >= len(p1) - 4:
                out.append(tuple(zip(p1, p2, strict=True)))
    return out


def twist_candidates() -> list[Cycle]:
    """Both pairs release, turn back, grip and twist (left = move 1), in every phase."""
    out = set()
    for length in (6, 8):
        per_pair: set[tuple[int, ...]] = set()
        for stroke in (1, 2):
            for seq in _with_pauses([6] + [2] * stroke + [5] + [1] * stroke, length):
                per_pair.update(seq[r:] + seq[:r] for r in range(length))
        first = [s for s in per_pair if s[0] == 6]  # fix pair 1's phase
        out.update(tuple(zip(a, b, strict=True)) for a in first for b in per_pair)
    return sorted(out)


def start_candidates() -> list[Cycle]:
    """Every closed 4-action cycle: each pair's four moves return every actor to its level."""
    words = [w for w in itertools.product(range(1, 8), repeat=4) if scripted.undoes_itself(w)]
    return [tuple(zip(a, b, strict=True)) for a in words for b in words]


_START_ENVS: dict[str, SkillEnv] = {}


def _play(env: SkillEnv, skill: str, steps: int) -> None:
    policy = scripted.HandCodedSkill(skill)
    for _ in range(steps):
        env.step(policy.act())


def screen_start(args: tuple[str, Cycle]) -> tuple[Cycle, float, bool]:
    """Degrees per action of start cycle + one ``rotate_x_neg`` cycle, the smaller of the two
    after the lift and after three ``rotate_y_neg`` cycles (fixed orientation), and whether it
    dropped the ball."""
    from dexgrip.backends import MujocoBackend

    _, start = args
    if not _START_ENVS:  # one backend per worker process, shared by its skill envs
        backend = MujocoBackend()
        for s in ("lift", "rotate_y_neg", "rotate_x_neg"):
            _START_ENVS[s] = SkillEnv(s, backend=backend)
    envs = _START_ENVS
    turns = []
    for before in ("lift", "rotate_y_neg"):
        posture = "rest" if before == "lift" else "grasp"
        quat = (0.8, 0.2, 0.3, 0.4)
        envs[before].reset(seed=0, options={"start": posture, "ball_quat": quat})
        script = scripted.SCRIPTS[before]
        steps = len(script.prefix) if before == "lift" else 3 * len(script.cycle)
        _play(envs[before], before, steps)
        env = envs["rotate_x_neg"]
        env.continue_episode()
        turned = 0.0
        for pair in start + scripted.SCRIPTS["rotate_x_neg"].cycle:
            _, _, term, _, info = env.step(pair_to_action(*pair))
            turned += info["angle_change"]
            if term:  # dropped
                return start, 0.0, True
        turns.append(turned)
    return start, min(turns) / 8, False


def _swap_pairs(cycle: Cycle) -> Cycle:
    return tuple((j, i) for i, j in cycle)


def screen(args: tuple[str, Cycle, int, float]) -> tuple[Cycle, float, bool]:
    """Degrees per action about the skill's axis (mean of two starts, or mean minus ``spread``
    standard deviations over ``ensemble`` randomised grippers), and whether it dropped."""
    skill, cycle, ensemble, spread = args
    env = SkillEnv(skill, randomize=True if ensemble else None)
    steps = 48
    per_start: list[float] = []
    dropped = False
    try:
        for seed in range(ensemble or 2):
            env.reset(seed=seed)
            turned = 0.0
            for t in range(steps):
                _, _, term, _, info = env.step(pair_to_action(*cycle[t % len(cycle)]))
                turned += info["angle_change"]
                if term:
                    dropped = True
                    break
            per_start.append(turned / steps)
    finally:
        env.close()
    if not ensemble:
        return cycle, float(np.mean(per_start)), dropped
    return cycle, float(np.mean(per_start) - spread * np.std(per_start)), dropped


def in_task(args: tuple[str, Cycle, int]) -> tuple[Cycle, float, float, float]:
    """Success rate, drops per task and median low-level actions inside the high-level task.

    ``kind``: ``"tilt"`` (all four tilts from an x cycle), ``"tilt_y"`` (the y tilts from a y
    cycle), ``"start"`` (the current tilts with this start cycle) or ``"twist"``."""
    kind, cycle, tasks, ensemble = args
    import gymnasium as gym

    from dexgrip.hierarchy import OptionSet
    from dexgrip.hierarchy.rule import QuadrantRulePolicy
    from dexgrip.training.hierarchical import evaluate_orient

    if kind == "tilt_y":
        gaits = {k: v for k, v in scripted.tilt_scripts(_swap_pairs(cycle)).items() if "_y_" in k}
    elif kind == "start":
        gaits = scripted.tilt_scripts(scripted.SCRIPTS["rotate_x_neg"].cycle, start=cycle)
    else:
        gaits = (scripted.tilt_scripts if kind == "tilt" else scripted.twist_scripts)(cycle)
    scripted.SCRIPTS.update(gaits)  # this worker's gaits; the others stay
    world = {"randomize": True, "sensors": "realistic"} if ensemble else {}
    env = gym.make("dexgrip/Orient-v0", options=OptionSet.hand_coded(), **world)  # 50 actions
    try:
        res = evaluate_orient(env, QuadrantRulePolicy(), tasks, seed=1000)
    finally:
        env.close()
    median = float(np.median(res.low_level_actions))
    return cycle, float(res.success.mean()), float(res.drops.sum() / tasks), median


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("tilt", "twist", "start"))
    parser.add_argument("--screen", type=int, default=2000, help="candidates tried alone")
    parser.add_argument("--finalists", type=int, default=20, help="tried inside the task")
    parser.add_argument("--tasks", type=int, default=60, help="random starts per finalist")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--axis", choices=("x", "y"), default="x", help="tilt: which tilts")
    parser.add_argument("--ensemble", type=int, default=0, help="randomised grippers (0: none)")
    parser.add_argument("--spread", type=float, default=1.0, help="std devs off the mean")
    args = parser.parse_args()
    kind = "tilt_y" if args.kind == "tilt" and args.axis == "y" else args.kind
    skill = {"tilt": "rotate_x_neg", "tilt_y": "rotate_y_neg", "twist": "rotate_left"}
    skill = skill.get(kind, "rotate_x_neg")  # start: measured on rotate_x_neg
    pool_of = {"twist": twist_candidates, "start": start_candidates}.get(kind, tilt_candidates)()
    if kind == "tilt_y":
        pool_of = [_swap_pairs(c) for c in pool_of]
    rng = np.random.default_rng(args.seed)
    picks = rng.permutation(len(pool_of))[: args.screen]
    candidates = [pool_of[i] for i in picks]
    with Pool(args.workers) as pool:
        if kind == "start":
            screened = pool.map(screen_start, [(skill, c) for c in candidates], chunksize=16)
        else:
            jobs = [(skill, c, args.ensemble, args.spread) for c in candidates]
            screened = pool.map(screen, jobs, chunksize=16)
        kept = sorted((r for r in screened if not r[2]), key=lambda r: -r[1])
        alone = "2 x 8 actions" if kind == "start" else "2 x 48 actions"
        print(f"stage 1: {len(kept)} of {len(candidates)} kept the ball ({skill}, {alone})")
        finalists = [c for c, _, _ in kept[: args.finalists]]
        speed = {c: v for c, v, _ in kept}
        results = pool.map(in_task, [(kind, c, args.tasks, args.ensemble) for c in finalists])
    print(f"{'deg/act':>7} {'success':>7} {'drops':>6} {'median LL':>9}  cycle")
    for cycle, success, drops, median in sorted(results, key=lambda r: (-r[1], r[2], r[3])):
        print(f"{speed[cycle]:>7.2f} {success:>7.1%} {drops:>6.3f} {median:>9.1f}  {cycle}")


if __name__ == "__main__":
    main()
