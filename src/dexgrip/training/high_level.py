"""The high-level phase of a run: SMDP Dyna-Q (by default) over the frozen options, checkpointed.

:func:`train_high_level` trains on ``dexgrip/Orient-v0`` one episode at a time, then evaluates
the greedy policy. Every ``checkpoint_every`` training episodes the agent file (its generator
included), the env's ``np_random`` state, the generators of the frozen skill agents (greedy
tie-breaks) and the per-episode rows are written atomically to ``checkpoint/``; each env reset
restores the simulator from a keyframe, so these states are all a resumed run needs. Every
``orient.check_every`` episodes a copy of the greedy policy runs on ``orient.check_episodes``
fixed starts (:func:`~dexgrip.training.hierarchical.check_greedy`), for ``robust_after``; with
a process pool the checks run there while training goes on, and each checkpoint waits for
the checks before it, so a checkpoint holds every check of its episodes.

The evaluations run the agent as its file rebuilds it on tasks seeded one by one
(:mod:`~dexgrip.training.tasks`), in chunks over a process pool, with a checkpoint after each
chunk of the nominal one; :func:`evaluate_randomized` is the second evaluation, on
randomised grippers, from the same starts.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Iterable
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from dexgrip.agents import load_agent
from dexgrip.hierarchy import OptionSet
from dexgrip.training.config import PipelineConfig
from dexgrip.training.hierarchical import (
    OrientEpisodes,
    OrientTrainingConfig,
    check_greedy,
    make_orient_agent,
    make_orient_env,
    orient_env_kwargs,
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
from dexgrip.training.tasks import TaskResults, TaskSeries, run_series

__all__ = [
    "CHECK_COLUMNS",
    "CHECK_SEED_OFFSET",
    "EVAL_SEED_OFFSET",
    "ORIENT_COLUMNS",
    "HighLevelResult",
    "evaluate_randomized",
    "train_high_level",
    "write_orient_csv",
]

logger = logging.getLogger(__name__)

#: Seed offset from ``run.seed`` of the greedy checks' fixed starts (the evaluations' is
#: ``EVAL_SEED_OFFSET``, the skills' too).
CHECK_SEED_OFFSET = 20_000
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


def _show(bar: Any, rows: list[list[Any]], new: int) -> None:
    """Advance ``bar`` by ``new`` episodes; recent success rate, last episode's actions."""
    recent = rows[-PROGRESS_WINDOW:]
    bar.set_postfix(
        success=f"{np.mean([r[3] for r in recent]):.0%}",
        hl=recent[-1][0],
        ll=recent[-1][1],
        refresh=False,
    )
    bar.update(new)


def _greedy_check(
    options: OptionSet, orient: OrientTrainingConfig, agent: Any, episodes: int, seed: int
) -> tuple[int, int, float]:
    """One greedy check (:func:`check_greedy`) in an env of its own; a worker's task."""
    env = make_orient_env(options, orient)
    try:
        return check_greedy(env, agent, episodes, seed=seed)
    finally:
        env.close()


class _HighLevelRun:
    """The state of one high-level phase: env, agent, rows, timers; checkpoints it."""

    def __init__(
        self, folder: RunFolder, cfg: PipelineConfig, options: Any, pool: Executor | None = None
    ) -> None:
        self.folder, self.cfg, self.options, self.pool = folder, cfg, options, pool
        self.pending: list[tuple[int, Future[tuple[int, int, float]]]] = []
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
        self.collect_checks()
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
        """Run a copy of the greedy policy on the fixed starts (in the pool if there is one);
        one row of checks, now or at :meth:`collect_checks`."""
        oc = self.cfg.orient
        t0 = time.perf_counter()
        # the check's own copy of the options: their generators stay untouched
        options = copy.deepcopy(self.env.unwrapped.option_set)
        seed = self.cfg.seed + CHECK_SEED_OFFSET
        if self.pool is not None:  # copies made now: training goes on with the originals
            agent = copy.deepcopy(self.agent)
            future = self.pool.submit(_greedy_check, options, oc, agent, oc.check_episodes, seed)
            self.pending.append((episodes_done, future))
        else:
            if self.check_env is None:
                self.check_env = make_orient_env(self.options, oc)
            self.check_env.unwrapped.option_set = options
            result = check_greedy(self.check_env, self.agent, oc.check_episodes, seed=seed)
            self.rows["checks"].append([episodes_done, *result])
        self.timing["check_seconds"] += time.perf_counter() - t0

    def collect_checks(self) -> None:
        """Wait for the checks still running in the pool; their rows, in order (a check that
        failed in its worker raises here, at the checkpoint after it)."""
        t0 = time.perf_counter()
        rows = [[episodes_done, *future.result()] for episodes_done, future in self.pending]
        self.rows["checks"].extend(rows)
        self.pending = []
        self.timing["check_seconds"] += time.perf_counter() - t0

    def run_training(self, total: int, seed: int, *, quiet: bool) -> None:
        """Training episodes from where the rows stand to ``total``."""
        done = len(self.rows["train"])
        bar = tqdm(total=total, initial=done, desc="high level", unit="ep", disable=quiet)
        try:
            for i in range(done, total):
                t0 = time.perf_counter()
                res = train_orient(self.env, self.agent, 1, seed=seed if i == 0 else None)
                self.rows["train"].extend(res.rows())
                self.timing["orient_train_seconds"] += time.perf_counter() - t0
                last = i + 1 == total
                if self.checks_on and ((i + 1) % self.cfg.orient.check_every == 0 or last):
                    self.check(i + 1)
                _show(bar, self.rows["train"], 1)
                if (i + 1) % self.cfg.checkpoint_every == 0 or last:
                    self.checkpoint()
        finally:
            bar.close()

    def saved_agent(self) -> Any:
        """The agent as its checkpoint file rebuilds it (what a resumed run has); the last
        training episode wrote that file, a run without training episodes writes it here."""
        state = self.folder.load_checkpoint()
        if state is None:
            self.checkpoint()
            state = self.folder.load_checkpoint()
        assert state is not None
        return load_agent(
            state["agent_path"],
            observation_space=self.env.observation_space,
            action_space=self.env.action_space,
        )

    def run_evaluation(self, seed: int, *, quiet: bool) -> None:
        """The greedy evaluation's tasks from where its rows stand (seeded task by task from
        ``seed``, in chunks over the run's pool; a checkpoint after each chunk)."""
        done, total = len(self.rows["eval"]), self.cfg.orient.eval_episodes
        if done >= total:
            return
        agent = self.saved_agent()
        series = TaskSeries(self.options, agent, seed, orient_env_kwargs(self.cfg.orient))
        bar = tqdm(total=total, initial=done, desc="evaluate", unit="ep", disable=quiet)
        t0 = time.perf_counter()

        def chunk_done(part: TaskResults) -> None:
            nonlocal t0
            self.rows["eval"].extend(part.episodes.rows())
            self.timing["evaluate_seconds"] += time.perf_counter() - t0
            _show(bar, self.rows["eval"], len(part))
            self.checkpoint()
            t0 = time.perf_counter()

        try:
            run_series(
                series,
                done,
                total - done,
                pool=self.pool,
                workers=self.cfg.workers,
                on_chunk=chunk_done,
            )
        finally:
            bar.close()

    def close(self) -> None:
        for _, future in self.pending:
            future.cancel()
        self.env.close()
        if self.check_env is not None:
            self.check_env.close()


def train_high_level(
    folder: RunFolder,
    cfg: PipelineConfig,
    options: Any,
    *,
    quiet: bool = False,
    pool: Executor | None = None,
) -> HighLevelResult:
    """Train and evaluate the high level with checkpoints; ``(agent, train, eval, checks,
    timing)`` (``checks``: rows of :data:`CHECK_COLUMNS`; ``timing``: :data:`TIMERS`, s).
    The greedy checks and the evaluation's tasks run in ``pool`` (a process pool of
    ``cfg.workers``) if given."""
    run = _HighLevelRun(folder, cfg, options, pool)
    try:
        run.restore()
        run.run_training(cfg.orient.episodes, cfg.seed, quiet=quiet)
        run.run_evaluation(cfg.seed + EVAL_SEED_OFFSET, quiet=quiet)
        if not run.rows["train"] and not run.rows["eval"]:
            run.checkpoint()
    finally:
        run.close()
    train = OrientEpisodes.from_rows(run.rows["train"])
    evaluation = OrientEpisodes.from_rows(run.rows["eval"])
    return run.agent, train, evaluation, run.rows["checks"], run.timing


def evaluate_randomized(
    folder: RunFolder,
    cfg: PipelineConfig,
    options: Any,
    agent: Any,
    *,
    quiet: bool = False,
    pool: Executor | None = None,
) -> tuple[dict[str, Any] | None, float]:
    """The greedy high level on ``randomize.episodes`` randomised grippers with the
    ``[randomize]`` sensors (tasks seeded one by one from the seed of the nominal evaluation,
    so task ``k`` starts from the same orientation; in ``pool`` if given); writes
    ``curves/orient_eval_randomized.csv`` and each episode's drawn gripper
    (``curves/randomized_physics.jsonl``); returns the summary (None when switched off) and
    the wall seconds it took."""
    if not cfg.randomized_evaluation or cfg.randomized_episodes == 0:
        return None, 0.0
    world = {**orient_env_kwargs(cfg.orient), **cfg.randomized_world()}
    series = TaskSeries(options, agent, cfg.seed + EVAL_SEED_OFFSET, world)
    t0 = time.perf_counter()
    bar = tqdm(total=cfg.randomized_episodes, desc="randomized", unit="ep", disable=quiet)
    try:
        result = run_series(
            series,
            0,
            cfg.randomized_episodes,
            pool=pool,
            workers=cfg.workers,
            on_chunk=lambda part: bar.update(len(part)),
        )
    finally:
        bar.close()
    folder.curves_dir.mkdir(exist_ok=True)
    write_orient_csv(folder.curves_dir / "orient_eval_randomized.csv", result.episodes)
    physics = "\n".join(str(p) for p in result.physics)
    atomic_write_text(folder.curves_dir / "randomized_physics.jsonl", physics + "\n")
    summary = {
        **result.episodes.summary(),
        "sensors": cfg.evaluation_sensors,
        "ranges": cfg.physics_ranges().to_dict(),
    }
    return summary, time.perf_counter() - t0
