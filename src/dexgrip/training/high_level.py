"""The high-level phase of a run: SMDP Q-learning over the frozen options, with checkpoints.

:func:`train_high_level` trains on ``dexgrip/Orient-v0`` one episode at a time, then evaluates
the greedy policy. Every ``checkpoint_every`` episodes the agent file (its generator
included), the env's ``np_random`` state, the generators of the frozen skill agents (greedy
tie-breaks) and the per-episode rows are written atomically to ``checkpoint/``; each env reset
restores the simulator from a keyframe, so these states are all a resumed run needs. Every
``orient.check_every`` episodes a copy of the greedy policy runs on ``orient.check_episodes``
fixed starts (:func:`~dexgrip.training.hierarchical.check_greedy`), for ``robust_after``.
:func:`evaluate_randomized` is the second evaluation, on randomised grippers.
"""

from __future__ import annotations

import copy
import json
import logging
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from dexgrip._atomic import jsonable
from dexgrip.agents import load_agent
from dexgrip.training.config import PipelineConfig
from dexgrip.training.hierarchical import (
    OrientEpisodes,
    check_greedy,
    evaluate_orient,
    make_orient_agent,
    make_orient_env,
    train_orient,
)
from dexgrip.training.run_folder import (
    RunFolder,
    RunFolderError,
    atomic_write_csv,
    atomic_write_text,
    get_rng_state,
    set_rng_state,
)
from dexgrip.training.skill_eval import EVAL_SEED_OFFSET

__all__ = [
    "CHECK_COLUMNS",
    "CHECK_SEED_OFFSET",
    "EVAL_SEED_OFFSET",
    "ORIENT_COLUMNS",
    "RANDOMIZED_SEED_OFFSET",
    "HighLevelResult",
    "evaluate_randomized",
    "train_high_level",
    "write_orient_csv",
]

logger = logging.getLogger(__name__)

#: Seed offsets from ``run.seed`` (the greedy evaluation's, ``EVAL_SEED_OFFSET``, is the skills'
#: too): the greedy checks' fixed starts and the agents' generators in the randomised evaluation.
CHECK_SEED_OFFSET = 20_000
RANDOMIZED_SEED_OFFSET = 30_000
#: Episodes over which the progress bar shows the success rate.
PROGRESS_WINDOW = 10
CHECK_COLUMNS = ("episodes_done", "successes", "attempts", "median_low_level_actions")
ORIENT_COLUMNS = (
    "episode",
    "high_level_actions",
    "low_level_actions",
    "drops",
    "success",
    "return",
    "greedy_changes",
    "true_success",
)
#: ``train_high_level``'s timers (wall s), kept in the checkpoint.
TIMERS = ("orient_train_seconds", "evaluate_seconds", "check_seconds")

#: ``(agent, train episodes, evaluation episodes, check rows, timing)``.
HighLevelResult = tuple[Any, OrientEpisodes, OrientEpisodes, list[list[Any]], dict[str, float]]


def write_orient_csv(path: Path, episodes: Any) -> None:
    """Per-episode rows (:data:`ORIENT_COLUMNS`) of an :class:`OrientEpisodes`."""
    atomic_write_csv(path, ORIENT_COLUMNS, [[k, *r] for k, r in enumerate(episodes.rows())])


def _option_rngs(options: Iterable[Any]) -> list[dict[str, Any] | None]:
    out: list[dict[str, Any] | None] = []
    for o in options:
        rng = getattr(o.policy, "rng", None)
        out.append(get_rng_state(rng) if isinstance(rng, np.random.Generator) else None)
    return out


def _restore_option_rngs(options: Iterable[Any], states: list[Any]) -> None:
    for o, st in zip(options, states, strict=True):
        if st is not None:
            o.policy.rng = set_rng_state(st)


class _HighLevelRun:
    """The state of one high-level phase: env, agent, rows, timers; checkpoints it."""

    def __init__(self, folder: RunFolder, cfg: PipelineConfig, options: Any) -> None:
        self.folder, self.cfg, self.options = folder, cfg, options
        self.env = make_orient_env(options, cfg.orient)
        self.agent = make_orient_agent(self.env, cfg.orient)
        self.rows: dict[str, list[list[Any]]] = {"train": [], "eval": [], "checks": []}
        self.timing = dict.fromkeys(TIMERS, 0.0)
        self.checks_on = cfg.orient.check_every > 0
        self.check_env: Any = None

    def restore(self) -> None:
        """Continue from ``checkpoint/`` if the folder has one."""
        state = self.folder.load_checkpoint()
        if state is None:
            return
        try:
            self.agent = load_agent(
                state["agent_path"],
                observation_space=self.env.observation_space,
                action_space=self.env.action_space,
            )
            self.env.unwrapped.np_random = set_rng_state(state["env_rng"])
            _restore_option_rngs(self.options, state["option_rngs"])
            rows = state["rows"]
            self.rows = {
                "train": list(rows["train"]),
                "eval": list(rows["eval"]),
                "checks": list(rows.get("checks", [])),
            }
            self.timing.update(state.get("timing", {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise RunFolderError(
                f"{self.folder.checkpoint_dir}: cannot resume from this checkpoint ({exc}); "
                "delete the checkpoint folder to redo the high level, or rerun with --force"
            ) from exc
        every = self.cfg.orient.check_every
        if "checks" not in state["rows"] and len(self.rows["train"]) >= every > 0:
            self.checks_on = False  # a partial series would make robust_after look earlier
            logger.warning(
                "%s: made without greedy checks; resuming without them (robust_after = null)",
                self.folder.checkpoint_dir,
            )

    def checkpoint(self) -> None:
        rows = self.rows
        self.folder.save_checkpoint(
            {
                "step": len(rows["train"]) + len(rows["eval"]),
                "phase": "eval" if rows["eval"] else "train",
                "env_rng": get_rng_state(self.env.unwrapped.np_random),
                "option_rngs": _option_rngs(self.options),
                "rows": rows,
                "timing": self.timing,
            },
            self.agent,
        )

    def check(self, episodes_done: int) -> None:
        """Run a copy of the greedy policy on the fixed starts; one row of checks."""
        oc = self.cfg.orient
        if self.check_env is None:
            self.check_env = make_orient_env(self.options, oc)
        t0 = time.perf_counter()
        # the check's own copy of the options: their generators stay untouched
        self.check_env.unwrapped.option_set = copy.deepcopy(self.env.unwrapped.option_set)
        seed = self.cfg.seed + CHECK_SEED_OFFSET
        result = check_greedy(self.check_env, self.agent, oc.check_episodes, seed=seed)
        self.rows["checks"].append([episodes_done, *result])
        self.timing["check_seconds"] += time.perf_counter() - t0

    def run_phase(self, phase: str, total: int, seed: int, *, quiet: bool) -> None:
        """``train`` or ``eval`` episodes from where the rows stand to ``total``."""
        done = len(self.rows[phase])
        timer = "orient_train_seconds" if phase == "train" else "evaluate_seconds"
        play = train_orient if phase == "train" else evaluate_orient
        desc = "high level" if phase == "train" else "evaluate"
        bar = tqdm(total=total, initial=done, desc=desc, unit="ep", disable=quiet)
        try:
            for i in range(done, total):
                t0 = time.perf_counter()
                res = play(self.env, self.agent, 1, seed=seed if i == 0 else None)
                self.rows[phase].extend(res.rows())
                self.timing[timer] += time.perf_counter() - t0
                last = i + 1 == total
                if phase == "train" and self.checks_on:
                    if (i + 1) % self.cfg.orient.check_every == 0 or last:
                        self.check(i + 1)
                recent = self.rows[phase][-PROGRESS_WINDOW:]
                bar.set_postfix(
                    success=f"{np.mean([r[3] for r in recent]):.0%}",
                    hl=recent[-1][0],
                    ll=recent[-1][1],
                    refresh=False,
                )
                bar.update(1)
                if (i + 1) % self.cfg.checkpoint_every == 0 or last:
                    self.checkpoint()
        finally:
            bar.close()

    def close(self) -> None:
        self.env.close()
        if self.check_env is not None:
            self.check_env.close()


def train_high_level(
    folder: RunFolder, cfg: PipelineConfig, options: Any, *, quiet: bool = False
) -> HighLevelResult:
    """Train and evaluate the high level with checkpoints; ``(agent, train, eval, checks,
    timing)`` (``checks``: rows of :data:`CHECK_COLUMNS`; ``timing``: :data:`TIMERS`, s)."""
    run = _HighLevelRun(folder, cfg, options)
    try:
        run.restore()
        run.run_phase("train", cfg.orient.episodes, cfg.seed, quiet=quiet)
        evaluation_seed = cfg.seed + EVAL_SEED_OFFSET
        run.run_phase("eval", cfg.orient.eval_episodes, evaluation_seed, quiet=quiet)
        if not run.rows["train"] and not run.rows["eval"]:
            run.checkpoint()
    finally:
        run.close()
    train = OrientEpisodes.from_rows(run.rows["train"])
    evaluation = OrientEpisodes.from_rows(run.rows["eval"])
    return run.agent, train, evaluation, run.rows["checks"], run.timing


def _with_fresh_generators(options: Any, agent: Any, seed: int) -> tuple[Any, Any]:
    """Copies of ``options`` and ``agent`` whose generators start from ``seed``: a result
    that depends on the learned tables and the seed, not on how many draws training and the
    first evaluation (or a resume) made."""
    options = copy.deepcopy(options)
    for k, option in enumerate(options):
        if isinstance(getattr(option.policy, "rng", None), np.random.Generator):
            option.policy.rng = np.random.default_rng(seed + 1 + k)
    agent = copy.deepcopy(agent)
    if isinstance(getattr(agent, "rng", None), np.random.Generator):
        agent.rng = np.random.default_rng(seed)
    return options, agent


def evaluate_randomized(
    folder: RunFolder, cfg: PipelineConfig, options: Any, agent: Any, *, quiet: bool = False
) -> tuple[dict[str, Any] | None, float]:
    """The greedy high level on ``randomize.episodes`` randomised grippers with the
    ``[randomize]`` sensors; writes ``curves/orient_eval_randomized.csv`` and each episode's
    drawn gripper (``curves/randomized_physics.jsonl``); returns the summary (None when
    switched off) and the wall seconds it took."""
    if not cfg.randomized_evaluation or cfg.randomized_episodes == 0:
        return None, 0.0
    options, agent = _with_fresh_generators(options, agent, cfg.seed + RANDOMIZED_SEED_OFFSET)
    env = make_orient_env(
        options, cfg.orient, sensors=cfg.evaluation_sensors, randomize=cfg.physics_ranges()
    )
    rows: list[list[Any]] = []
    physics: list[str] = []
    t0 = time.perf_counter()
    try:
        episodes = range(cfg.randomized_episodes)
        for i in tqdm(episodes, desc="randomized", unit="ep", disable=quiet):
            start = cfg.seed + EVAL_SEED_OFFSET if i == 0 else None
            rows.extend(evaluate_orient(env, agent, 1, seed=start).rows())
            physics.append(json.dumps(jsonable(env.unwrapped.physics)))
    finally:
        env.close()
    result = OrientEpisodes.from_rows(rows)
    folder.curves_dir.mkdir(exist_ok=True)
    write_orient_csv(folder.curves_dir / "orient_eval_randomized.csv", result)
    atomic_write_text(folder.curves_dir / "randomized_physics.jsonl", "\n".join(physics) + "\n")
    summary = {
        **result.summary(),
        "sensors": cfg.evaluation_sensors,
        "ranges": cfg.physics_ranges().to_dict(),
    }
    return summary, time.perf_counter() - t0
