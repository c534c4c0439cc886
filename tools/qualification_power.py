"""How often qualification's drop test keeps a learned option, by how much more it drops.

python tools/qualification_power.py [--runs 400] [--rate 0.01] [--first 120] [--confirm 500]
                                    [--ratios 0.5,1,1.5,2,3] [--sims 20000] [--seed 0]
python tools/qualification_power.py --from RUN/options/qualification.json

Models the drops charged to one option as independent per run: the gait drops the ball with
probability ``--rate`` per run, the learned option with ``ratio x rate``, each makes ``--runs``
runs in ``--confirm`` tasks (and the same share of them in the first ``--first`` tasks, which
the confirming trial repeats). Prints, per ratio, the probability that the learned option
passes the drop test of :func:`dexgrip.training.qualify.compare` (no drops, or a rate per run
no higher than the gait's) in the first stage alone, and in both stages as qualification runs
them. ``--from`` takes the gait's runs and rate per run from a run's report (each confirmed
skill, or the first stage where none was confirmed). The other two tests (success, paired
low-level actions) are not modelled: they can only lower these numbers.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def passes(drops: np.ndarray, base: np.ndarray, runs: int, base_runs: int) -> np.ndarray:
    """The drop test, vectorised: no drops, or no higher a rate per run than the base's."""
    return (drops == 0) | (drops * base_runs <= base * runs)


def keep_probability(
    rate: float, ratio: float, runs: int, first: int, confirm: int, sims: int, seed: int
) -> tuple[float, float]:
    """P(pass stage 1), P(pass both stages) for a learned option dropping ``ratio x rate``."""
    rng = np.random.default_rng(seed)
    early = max(1, round(runs * first / confirm))
    late = max(runs - early, 0)
    learned = min(ratio * rate, 1.0)
    g1, l1 = rng.binomial(early, rate, sims), rng.binomial(early, learned, sims)
    g2, l2 = g1 + rng.binomial(late, rate, sims), l1 + rng.binomial(late, learned, sims)
    one = passes(l1, g1, early, early)
    return float(one.mean()), float((one & passes(l2, g2, runs, runs)).mean())


def from_report(path: Path) -> list[tuple[str, int, float]]:
    """(skill, gait runs, gait drops per run) of every skill in a qualification report, from
    the last stage on the model."""
    out = []
    for entry in json.loads(path.read_text())["skills"]:
        nominal = [s for s in entry["stages"] if s.get("world", "nominal") == "nominal"]
        last = nominal[-1]  # the model's last stage (a later one may be on drawn grippers)
        runs = int(last["hand_runs"])
        if runs:
            out.append((entry["skill"], runs, last["hand_drops"] / runs))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=400, help="the gait's runs in --confirm tasks")
    p.add_argument("--rate", type=float, default=0.01, help="the gait's drops per run")
    p.add_argument("--first", type=int, default=120)
    p.add_argument("--confirm", type=int, default=500)
    p.add_argument("--ratios", default="0.5,1,1.5,2,3")
    p.add_argument("--sims", type=int, default=20000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--from", dest="report", type=Path, default=None)
    args = p.parse_args()
    ratios = [float(r) for r in args.ratios.split(",")]
    cases = [("model", args.runs, args.rate)]
    if args.report is not None:
        cases = from_report(args.report)
    print("| case | gait runs | gait drops per run | ratio | P(keep), stage 1 | P(keep), both |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, runs, rate in cases:
        for ratio in ratios:
            one, both = keep_probability(
                rate, ratio, runs, args.first, args.confirm, args.sims, args.seed
            )
            print(f"| {name} | {runs} | {rate:.4f} | {ratio:g} | {one:.2f} | {both:.2f} |")


if __name__ == "__main__":
    main()
