"""Recording and loading Minari datasets of the hand-coded gaits (``dexgrip record``).

    python benchmarks/bench_record.py [--steps 10000] [--skills all] [--root DIR]

For each skill: record ``--steps`` actions of its gait on ``dexgrip/Skill-v0`` (what
``dexgrip record --skill SKILL --steps N`` does), then load the dataset with
``minari.load_dataset`` and read every episode's arrays, infos included. Prints wall seconds
for both, the dataset's size and the load average (the machine is shared).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import gymnasium as gym

import dexgrip  # noqa: F401  (registers the envs)
from dexgrip.constants import SKILLS


def _size_mb(folder: Path) -> float:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6


def one(skill: str, steps: int, seed: int) -> tuple[int, float, float, float]:
    """(episodes, record s, load s, MB) of one gait's dataset."""
    import minari

    from dexgrip.training.recording import GaitPolicy, record

    dataset_id = f"dexgrip/{skill}/gait-v0"
    t0 = time.perf_counter()
    env = gym.make("dexgrip/Skill-v0", skill=skill)
    try:
        record(dataset_id, env, GaitPolicy(skill), steps, seed=seed)
    finally:
        env.close()
    t1 = time.perf_counter()
    ds = minari.load_dataset(dataset_id)
    n = 0
    for ep in ds.iterate_episodes():
        n += len(ep.actions) + len(ep.infos["sensors"]["actor_positions"])
    t2 = time.perf_counter()
    assert ds.total_steps == steps and n == 2 * steps + ds.total_episodes
    return ds.total_episodes, t1 - t0, t2 - t1, _size_mb(Path(ds.storage.data_path))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--steps", type=int, default=10_000)
    p.add_argument("--skills", default="all", help="comma-separated names or 'all'")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--root", default=None, help="Minari root (default: a temporary folder)")
    args = p.parse_args()
    root = args.root or tempfile.mkdtemp(prefix="bench-record-")
    os.environ["MINARI_DATASETS_PATH"] = root
    skills = list(SKILLS) if args.skills == "all" else args.skills.split(",")
    print(f"{args.steps} actions per gait, datasets in {root}, cores {os.cpu_count()}")
    print("| skill | episodes | record s | load s | total s | MB | load avg |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for skill in skills:
        eps, rec, load, mb = one(skill, args.steps, args.seed)
        avg = os.getloadavg()[0]
        print(
            f"| {skill} | {eps} | {rec:.1f} | {load:.1f} | {rec + load:.1f} | {mb:.1f} "
            f"| {avg:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
