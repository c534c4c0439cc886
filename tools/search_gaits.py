"""Search closed finger-pair cycles for the hand-coded tilt or twist gaits (docs/skills.md).

python tools/search_gaits.py tilt|twist [--screen 2000] [--finalists 20] [--tasks 60] [--seed 0]
python tools/search_gaits.py twist --robust [--min-speed 4] [--finalists 20] [--in-task 3]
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

``--robust`` (twists) screens for drops instead of speed, on grippers that break today's gait:
stage 0 keeps the candidates that turn at least ``--min-speed`` deg/action on the nominal
model (one start, 24 actions); the *hard grippers* are those of 200 drawn from the default
``PhysicsRanges`` (seeds 0-199) on which the ``--baseline`` cycle (default: today's
``rotate_left``) drops the ball within 24 actions from ``grasp`` (the first 20 grippers if it
never does); stage 1 plays each candidate on the first 20 of them and stops at its
seventh drop; the ``--finalists`` with the fewest drops (ties in the candidates' order) and
the baseline are played on 200 fresh grippers (seeds 300-499) and printed by drops, then
degrees per action over the 24 actions (a drop ends a run's turning); stage 2 runs the best
``--in-task`` of them in the task on ``--tasks`` randomised starts (``realistic`` sensors,
seed 5000) and as many nominal ones (seed 10000). ``--robust`` tries every candidate
(``--screen`` and ``--seed`` do not apply).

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
from typing import Any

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


def _cycle(text: str) -> Cycle:
    """``"6,1 2,6 7,2"`` -> ((6, 1), (2, 6), (7, 2))."""
    try:
        pairs = [tuple(int(m) for m in word.split(",")) for word in text.split()]
    except ValueError:
        pairs = []
    if not pairs or any(len(p) != 2 or not all(1 <= m <= 7 for m in p) for p in pairs):
        raise argparse.ArgumentTypeError(f"{text!r} is not a cycle of moves i,j in 1-7")
    return tuple((p[0], p[1]) for p in pairs)


def _play_cycle(env: SkillEnv, cycle: Cycle, seed: int, steps: int = 24) -> tuple[bool, float]:
    """Whether ``cycle`` dropped the ball from ``grasp`` within ``steps`` actions, and its
    degrees per action about the skill's axis."""
    env.reset(seed=seed)
    turned = 0.0
    for t in range(steps):
        _, _, term, _, info = env.step(pair_to_action(*cycle[t % len(cycle)]))
        turned += info["angle_change"]
        if term:
            return True, turned / steps
    return False, turned / steps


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
            lost, speed = _play_cycle(env, cycle, seed, steps)
            dropped = dropped or lost
            per_start.append(speed)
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
    if kind == "tilt_y":
        gaits = {k: v for k, v in scripted.tilt_scripts(_swap_pairs(cycle)).items() if "_y_" in k}
    elif kind == "start":
        gaits = scripted.tilt_scripts(scripted.SCRIPTS["rotate_x_neg"].cycle, start=cycle)
    else:
        gaits = (scripted.tilt_scripts if kind == "tilt" else scripted.twist_scripts)(cycle)
    res = _rule_policy_tasks(gaits, tasks, seed=1000, randomised=bool(ensemble))
    median = float(np.median(res.low_level_actions))
    return cycle, float(res.success.mean()), float(res.drops.sum() / tasks), median


def _rule_policy_tasks(gaits: dict[str, Any], tasks: int, *, seed: int, randomised: bool) -> Any:
    """``tasks`` episodes of the task (rule policy, hand-coded options) with ``gaits`` in
    place of this worker's gaits; randomised grippers with ``realistic`` sensors, or nominal."""
    import gymnasium as gym

    from dexgrip.hierarchy import OptionSet
    from dexgrip.hierarchy.rule import QuadrantRulePolicy
    from dexgrip.training.hierarchical import evaluate_orient

    scripted.SCRIPTS.update(gaits)  # this worker's gaits; the others stay
    world = {"randomize": True, "sensors": "realistic"} if randomised else {}
    env = gym.make("dexgrip/Orient-v0", options=OptionSet.hand_coded(), **world)  # 50 actions
    try:
        return evaluate_orient(env, QuadrantRulePolicy(), tasks, seed=seed)
    finally:
        env.close()


_ROBUST_ENVS: dict[bool, SkillEnv] = {}


def _robust_env(randomize: bool) -> SkillEnv:
    if randomize not in _ROBUST_ENVS:  # one env of each kind per worker process
        _ROBUST_ENVS[randomize] = SkillEnv("rotate_left", randomize=True if randomize else None)
    return _ROBUST_ENVS[randomize]


def nominal_speed(cycle: Cycle) -> tuple[Cycle, float]:
    """Degrees per action on the nominal model (seed 0, 24 actions); -1 if it dropped."""
    dropped, speed = _play_cycle(_robust_env(False), cycle, seed=0)
    return cycle, -1.0 if dropped else speed


def drops_on(args: tuple[Cycle, tuple[int, ...], int]) -> tuple[Cycle, int, float]:
    """Drops of ``cycle`` on the randomised grippers ``seeds`` (stopping after ``give_up``
    drops; 0 = never) and its mean degrees per action over those played."""
    cycle, seeds, give_up = args
    env = _robust_env(True)
    drops, speeds = 0, []
    for seed in seeds:
        dropped, speed = _play_cycle(env, cycle, seed)
        drops += dropped
        speeds.append(speed)
        if give_up and drops >= give_up:
            break
    return cycle, drops, float(np.mean(speeds))


def robust_twists(pool: Pool, args: argparse.Namespace) -> list[Cycle]:
    """Stages 0, 1 and 1b of ``--robust``; returns the ``--in-task`` best, today's gait last."""
    gait = args.baseline or scripted.SCRIPTS["rotate_left"].cycle
    fast = [c for c, v in pool.map(nominal_speed, twist_candidates(), 64) if v >= args.min_speed]
    gait_drops = pool.map(drops_on, [(gait, (s,), 0) for s in range(200)])
    hard = tuple(s for s, (_, d, _) in enumerate(gait_drops) if d)[:20] or tuple(range(20))
    print(
        f"stage 0: {len(fast)} candidates >= {args.min_speed} deg/action; today's gait drops "
        f"the ball on {sum(d for _, d, _ in gait_drops)} of 200 grippers"
    )
    screened = pool.map(drops_on, [(c, hard, 7) for c in fast], 8)
    ranked = [c for c, _, _ in sorted(screened, key=lambda r: r[1]) if c != gait]
    best = ranked[: args.finalists]
    final = pool.map(drops_on, [(c, tuple(range(300, 500)), 0) for c in [*best, gait]])
    final.sort(key=lambda r: (r[1], -r[2]))
    print(f"stage 1: {'drops':>5} {'deg/act':>7}  cycle (200 randomised grippers, 24 actions)")
    for cycle, drops, speed in final:
        print(f"         {drops:>5} {speed:>7.2f}  {cycle}")
    return [*[c for c, _, _ in final if c != gait][: args.in_task], gait]


def robust_in_task(args: tuple[str, Cycle, int]) -> tuple[str, Cycle, float, float, float]:
    """True success, drops per task and median low-level actions of both twists from ``cycle``
    in the task (rule policy): ``"randomised"`` (realistic sensors, seed 5000) or
    ``"nominal"`` (seed 10000)."""
    world, cycle, tasks = args
    randomised = world == "randomised"
    seed = 5000 if randomised else 10000
    res = _rule_policy_tasks(scripted.twist_scripts(cycle), tasks, seed=seed, randomised=randomised)
    summary = res.summary()
    drops = float(res.drops.sum() / tasks)
    median = float(summary["median_low_level_actions"])
    return world, cycle, float(summary["true_success_rate"]), drops, median


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("tilt", "twist", "start"))
    parser.add_argument("--screen", type=int, default=2000, help="candidates tried alone")
    parser.add_argument(
        "--finalists", type=int, default=20, help="tried inside the task (--robust: on 200)"
    )
    parser.add_argument("--tasks", type=int, default=60, help="random starts per finalist")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--axis", choices=("x", "y"), default="x", help="tilt: which tilts")
    parser.add_argument("--ensemble", type=int, default=0, help="randomised grippers (0: none)")
    parser.add_argument("--spread", type=float, default=1.0, help="std devs off the mean")
    parser.add_argument("--robust", action="store_true", help="twist: screen for drops")
    parser.add_argument("--min-speed", type=float, default=4.0, help="--robust stage 0")
    parser.add_argument("--in-task", type=int, default=3, help="--robust stage 2 candidates")
    parser.add_argument(
        "--baseline", type=_cycle, default=None, help='--robust: the gait to beat, "6,1 2,6 ..."'
    )
    args = parser.parse_args()
    if args.robust:
        if args.kind != "twist":
            parser.error("--robust searches twists only")
        with Pool(args.workers) as pool:
            finalists = robust_twists(pool, args)
            jobs = [(w, c, args.tasks) for c in finalists for w in ("randomised", "nominal")]
            results = pool.map(robust_in_task, jobs)
        print(f"{'world':>10} {'success':>7} {'drops':>6} {'median LL':>9}  cycle")
        for world, cycle, success, drops, median in results:
            print(f"{world:>10} {success:>7.1%} {drops:>6.3f} {median:>9.1f}  {cycle}")
        return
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
