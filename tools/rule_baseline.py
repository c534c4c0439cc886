"""The hand-coded high level over a set of options: where an episode's actions go.

python tools/rule_baseline.py [--starts 200] [--first-seed 10000] [--quadrant-margin 0] [--margin 5]
                              [--settle-steps 2] [--cycle-stops] [--beside-top 90]
python tools/rule_baseline.py --randomize | --only actuator_lag=0.7 [--sensors realistic]
python tools/rule_baseline.py --options runs/full/options [--learned home_at_end=false]
                              [--gaits rotate_right,rotate_left]

Runs ``QuadrantRulePolicy`` on ``OrientEnv.reset(seed=k)`` for ``--starts`` seeds from
``--first-seed`` and prints success, drops (and the skills that dropped the ball), the median
and mean low-level and high-level actions, the low-level actions per skill, how often a tilt
gait starts after another skill (the first cycle of such a start turns the ball little:
``tools/measure_gaits.py --cycles``) and the longest ``lift``.

``--options`` takes a frozen options folder (default: the hand-coded gaits); ``--learned
KEY=VALUE`` (repeatable, the value is JSON) changes an ``Option`` field of its learned options
(``home_at_end=false stop_at_home=true`` is how learned options ended before
``home_at_end``); ``--gaits`` puts the hand-coded gaits of those skills in their place;
``--cycle-stops`` lets the tilt gaits stop only at the end of a cycle, as before they stopped
on top mid-cycle (``stop_on_top=False, stop_beside_top=90, home_at_end=False``);
``--beside-top DEG`` sets the tilt gaits' ``stop_beside_top`` alone (90: they never stop
beside the top).

``--randomize`` draws a gripper from the default ``PhysicsRanges`` at every start;
``--only CONDITION`` instead takes one of ``dexgrip robustness``'s one-at-a-time conditions
(the nominal gripper but for one range at one end, named like ``actuator_lag=0.7``). ``--sensors``
chooses the sensor profile (default ``realistic`` with either, else ``ideal``). The success
printed first is the one the sensors declared, then the simulator's true one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections import Counter

import numpy as np

from dexgrip.backends.randomization import PhysicsRanges
from dexgrip.constants import SKILLS
from dexgrip.hierarchy import Option, OptionSet, OrientEnv, hand_coded_option
from dexgrip.hierarchy.options import TILT_SKILLS
from dexgrip.hierarchy.rule import QuadrantRulePolicy
from dexgrip.training.robustness import conditions
from dexgrip.training.truth import true_success

TILTS = {SKILLS.index(s) for s in TILT_SKILLS}


def _after(previous: int | None) -> str:
    if previous is None:
        return "at the start"
    if previous in TILTS:
        return "after another tilt"
    return "after the lift" if previous == 0 else f"after {SKILLS[previous]}"


def _options(args: argparse.Namespace) -> OptionSet:
    options = OptionSet.load(args.options) if args.options else OptionSet.hand_coded()
    changes = {}
    for item in args.learned:
        key, _, value = item.partition("=")
        changes[key] = json.loads(value)
    gaits = {s for s in args.gaits.split(",") if s}
    unknown = gaits - set(SKILLS)
    if unknown:
        raise SystemExit(f"--gaits: unknown skills {sorted(unknown)}; choose from {SKILLS}")

    def chosen(option: Option) -> Option:
        if option.skill in gaits:
            option = hand_coded_option(option.skill)
        elif option.source == "agent":
            option = dataclasses.replace(option, **changes)
        if args.cycle_stops and option.source == "hand_coded" and option.skill in TILT_SKILLS:
            option = dataclasses.replace(
                option, stop_on_top=False, stop_beside_top=90.0, home_at_end=False
            )
        elif args.beside_top is not None and option.source == "hand_coded":
            option = dataclasses.replace(option, stop_beside_top=args.beside_top)
        return option

    return OptionSet([chosen(o) for o in options])


def _ranges(args: argparse.Namespace) -> PhysicsRanges | None:
    if args.only:
        named = {c.name: c.ranges for c in conditions()}
        if args.only not in named:
            raise SystemExit(f"--only {args.only!r}: choose one of {sorted(named)}")
        return named[args.only]
    return PhysicsRanges() if args.randomize else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=200)
    parser.add_argument("--first-seed", type=int, default=10000)
    parser.add_argument("--quadrant-margin", type=float, default=0.0, help="deg")
    parser.add_argument("--margin", type=float, default=5.0, help="deg")
    parser.add_argument("--settle-steps", type=int, default=2, help="OrientEnv settle_steps")
    parser.add_argument("--options", default=None, help="a frozen options folder")
    parser.add_argument("--learned", action="append", default=[], help="KEY=JSON")
    parser.add_argument("--gaits", default="", help="skills whose gaits replace them")
    parser.add_argument("--cycle-stops", action="store_true", help="tilts stop at cycle ends")
    parser.add_argument("--beside-top", type=float, default=None, help="tilts' stop_beside_top")
    parser.add_argument("--randomize", action="store_true", help="default PhysicsRanges")
    parser.add_argument("--only", default="", help="a robustness condition, NAME=END")
    parser.add_argument("--sensors", default=None, help="ideal or realistic")
    args = parser.parse_args()
    if args.cycle_stops and args.beside_top is not None:
        parser.error("--cycle-stops sets --beside-top 90 itself; give one of them")
    if args.beside_top is not None and not 0.0 <= args.beside_top <= 90.0:
        parser.error(f"--beside-top {args.beside_top:g}: give an elevation in [0, 90] deg")
    ranges = _ranges(args)
    env = OrientEnv(
        _options(args),
        margin=args.margin,
        quadrant_margin=args.quadrant_margin,
        settle_steps=args.settle_steps,
        randomize=ranges,
        sensors=args.sensors or ("ideal" if ranges is None else "realistic"),
    )
    policy = QuadrantRulePolicy()
    low, high, successes, truths, drops, lifts = [], [], 0, 0, 0, []
    per_skill: Counter[str] = Counter()
    dropped_in: Counter[str] = Counter()
    tilt_starts: Counter[str] = Counter()
    for seed in range(args.first_seed, args.first_seed + args.starts):
        obs, info = env.reset(seed=seed)
        done, previous, actions = False, None, 0
        while not done and actions < 50:
            action = policy.act(obs)
            obs, _, done, _, info = env.step(action)
            actions += 1
            per_skill[SKILLS[action]] += info["duration"]
            dropped_in[SKILLS[action]] += int(info["dropped"])
            if action == 0:
                lifts.append(info["duration"])
            if action in TILTS and previous != action:
                tilt_starts[_after(previous)] += 1
            previous = action
        low.append(info["low_level_steps"])
        high.append(actions)
        successes += int(info["success"])
        truths += int(bool(true_success(env)))
        drops += info["drops"]
    env.close()
    n = args.starts
    print(
        f"{n} starts: success {successes}/{n} (true {truths}/{n}), drops {drops} "
        f"{dict(+dropped_in)}, low-level median {np.median(low):g} (mean {np.mean(low):.1f}, "
        f"max {max(low)}), high-level median {np.median(high):g} ({high.count(50)} ran out of "
        f"the 50), longest lift {max(lifts)}"
    )
    print("low-level actions per episode:", {k: round(v / n, 1) for k, v in per_skill.items()})
    print("tilt gait starts per episode:", {k: round(v / n, 2) for k, v in tilt_starts.items()})


if __name__ == "__main__":
    main()
