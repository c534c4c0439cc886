"""Training skills: one (:func:`train_skill`) or many in worker processes (:func:`train_skills`,
and :func:`run_skill_jobs` under it, which the pipeline uses too).

A trained skill's files are written in one place, :func:`write_skill_files`:
``SKILL.npz`` (the agent), ``SKILL.csv`` (its learning curve), then ``SKILL.json`` (its
record) last, so that a record marks a skill as finished.
"""

from __future__ import annotations

import logging
import os
import queue as queue_module
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm.auto import tqdm

from dexgrip._atomic import atomic_write_json
from dexgrip.agents import BaseAgent, TabularAgent, load_agent
from dexgrip.envs.observations import LABELLED_VIEWS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.envs.skills import skill_spec
from dexgrip.hierarchy.options import SKILL_ACTION_SPACE
from dexgrip.training.demonstrations import (
    prefer_pause_on_ties,
    seed_from_dataset,
    seed_from_demonstrations,
)
from dexgrip.training.in_task import (
    COST_SEED_OFFSET,
    OptionLearner,
    gait_in_task,
    measure_cost_to_go,
    run_in_task,
    task_option_kwargs,
    task_option_space,
)
from dexgrip.training.loop import Episodes, EpisodeStats, train
from dexgrip.training.run_folder import atomic_write_csv
from dexgrip.training.skill_config import (
    ALGORITHMS,
    LAMBDA_ALGORITHMS,
    SkillTrainingConfig,
    default_config,
)
from dexgrip.training.skill_eval import EVAL_SEED_OFFSET, evaluate_skill, evaluation_starts
from dexgrip.training.skill_training_env import make_skill_env
from dexgrip.training.workers import progress_queue, worker_pool

__all__ = [
    "DEMO_SEED_OFFSET",
    "SKILL_COLUMNS",
    "SkillBars",
    "SkillResult",
    "label_agent",
    "make_agent",
    "run_skill_jobs",
    "skill_record",
    "train_and_save",
    "train_skill",
    "train_skills",
    "write_skill_files",
]

logger = logging.getLogger(__name__)

#: Columns of a skill's learning curve ``SKILL.csv``.
SKILL_COLUMNS = ("episode", "return", "length", "reward_per_step")
#: The gait demonstrations start from the config's seed plus this (apart from training's).
DEMO_SEED_OFFSET = 7919
#: ``objective="task"``: the tasks of the demonstrations and of training start from the
#: config's seed plus these (apart from each other, qualification's and evaluation's).
IN_TASK_DEMO_SEED_OFFSET = 30011
IN_TASK_SEED_OFFSET = 104729
#: Seconds between two looks at the workers' progress queue.
POLL_S = 0.5
#: Episodes per skill in the progress bar's running mean of reward per step.
PROGRESS_WINDOW = 25


def make_agent(env: gym.Env, config: SkillTrainingConfig) -> TabularAgent:
    """A fresh agent of ``config.algorithm`` for ``env``'s spaces."""
    return agent_for_spaces(env.observation_space, env.action_space, config)


def agent_for_spaces(
    observation_space: gym.Space, action_space: gym.Space, config: SkillTrainingConfig
) -> TabularAgent:
    """A fresh agent of ``config.algorithm`` for these spaces."""
    cls = ALGORITHMS[config.algorithm]
    kw: dict[str, Any] = {
        "alpha": config.alpha,
        "gamma": config.gamma,
        "epsilon": config.epsilon,
        "q_init": config.q_init,
        "seed": config.seed,
    }
    if config.algorithm in LAMBDA_ALGORITHMS:
        kw.update(lam=config.lam, trace=config.trace)
    return cls(observation_space, action_space, **kw)


@dataclass
class SkillResult:
    """A trained skill: the agent, its online training episodes and what it cost."""

    skill: str
    agent: TabularAgent
    episodes: Episodes
    wall_seconds: float
    """Wall time of demonstrations + online training, s."""
    config: SkillTrainingConfig
    env_steps: int = 0
    """Low-level actions taken in training (demonstrations included; starts excluded)."""
    demo: dict[str, float] = field(default_factory=dict)
    path: Path | None = None
    cost_to_go: dict[str, Any] | None = None
    """``objective="task"``: the cost to go it learned against (:meth:`CostToGo.to_dict`)."""


def _seed_demonstrations(
    agent: TabularAgent, env: gym.Env, skill: str, cfg: SkillTrainingConfig
) -> dict[str, float]:
    """The config's hand-coded initial policy in ``agent`` (dataset or gait); its stats."""
    if not cfg.demo_episodes:
        return {}
    sweeps, alpha = cfg.demo_sweeps, cfg.demo_alpha
    if cfg.demo_dataset is not None:
        return seed_from_dataset(
            agent, env, skill, cfg.demo_dataset, cfg.demo_episodes, sweeps=sweeps, alpha=alpha
        )
    seed = cfg.seed + DEMO_SEED_OFFSET
    return seed_from_demonstrations(
        agent, env, skill, cfg.demo_episodes, sweeps=sweeps, alpha=alpha, seed=seed
    )


def _budget(
    cfg: SkillTrainingConfig, callback: Callable[[EpisodeStats], bool | None] | None
) -> Callable[[EpisodeStats], bool | None]:
    """The episode callback of :func:`train`: ``callback``, then stop at ``max_actions``."""
    spent = 0  # online actions

    def cb(stats: EpisodeStats) -> bool | None:
        nonlocal spent
        spent += stats.length
        if callback is not None and callback(stats) is False:
            return False
        if cfg.max_actions is not None and spent >= cfg.max_actions:
            return False
        return None

    return cb


def train_skill(
    skill: str,
    config: SkillTrainingConfig | None = None,
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    callback: Callable[[EpisodeStats], bool | None] | None = None,
) -> SkillResult:
    """Train one skill with ``config`` (default: :func:`default_config`).

    ``env_kwargs`` go to ``SkillEnv`` (e.g. ``lift_height``, ``step_reward``,
    ``lateral_modes``); ``callback`` as in :func:`dexgrip.training.train` (return ``False``
    to stop).
    """
    skill_spec(skill)
    cfg = default_config(skill) if config is None else config
    if cfg.objective == "task":
        if env_kwargs:
            raise ValueError(
                f"objective='task' learns in the default task, which takes no env_kwargs "
                f"(got {sorted(env_kwargs)}); leave them out or use objective='skill'"
            )
        return _train_in_task(skill, cfg, callback)
    env = make_skill_env(skill, **cfg.env_kwargs(), env_kwargs=env_kwargs)
    agent = make_agent(env, cfg)
    label_agent(agent, skill, cfg.observation)
    t0 = time.perf_counter()
    try:
        demo = _seed_demonstrations(agent, env, skill, cfg)
        res = train(env, agent, cfg.episodes, seed=cfg.seed, callback=_budget(cfg, callback))
        if cfg.pause_tiebreak:
            prefer_pause_on_ties(agent)
    finally:
        env.close()
    wall = time.perf_counter() - t0
    steps = int(res.lengths.sum()) + int(demo.get("transitions", 0))
    return SkillResult(skill, agent, res, wall, cfg, env_steps=steps, demo=demo)


def label_agent(agent: BaseAgent, skill: str, observation: str) -> None:
    """Label ``agent`` (saved with it) with its ``skill``, which an option set checks, and
    with its ``observation`` where its space does not tell the view (``LABELLED_VIEWS``)."""
    agent.labels["skill"] = skill
    if observation in LABELLED_VIEWS:
        agent.labels["observation"] = observation


def _train_in_task(
    skill: str,
    cfg: SkillTrainingConfig,
    callback: Callable[[EpisodeStats], bool | None] | None,
) -> SkillResult:
    """Train ``skill`` as its option inside the task (``cfg.objective == "task"``)."""
    agent = agent_for_spaces(task_option_space(cfg.observation), SKILL_ACTION_SPACE, cfg)
    label_agent(agent, skill, cfg.observation)
    option = task_option_kwargs(skill, cfg.observation)
    t0 = time.perf_counter()
    cost = measure_cost_to_go(cfg.cost_tasks, seed=cfg.seed + COST_SEED_OFFSET)
    demo: dict[str, float] = {}
    if cfg.demo_episodes:
        demo = gait_in_task(
            skill,
            agent,
            cost,
            cfg.demo_episodes,
            sweeps=cfg.demo_sweeps,
            alpha=cfg.demo_alpha,
            seed=cfg.seed + IN_TASK_DEMO_SEED_OFFSET,
            option_kwargs=option,
        )
    runs = run_in_task(
        skill,
        OptionLearner(agent),
        cost,
        runs=cfg.episodes,
        max_actions=cfg.max_actions,
        seed=cfg.seed + IN_TASK_SEED_OFFSET,
        option_kwargs=option,
        callback=callback,
    )
    if cfg.pause_tiebreak:
        prefer_pause_on_ties(agent)
    wall = time.perf_counter() - t0
    episodes = Episodes.from_lists([r.return_ for r in runs], [r.length for r in runs])
    steps = int(episodes.lengths.sum()) + int(demo.get("transitions", 0))
    result = SkillResult(skill, agent, episodes, wall, cfg, env_steps=steps, demo=demo)
    result.cost_to_go = cost.to_dict()
    return result


def skill_record(result: SkillResult, **extra: Any) -> dict[str, Any]:
    """The JSON record of a trained skill: config, episodes, cost; ``extra`` keys inserted
    after ``wall_seconds`` (evaluation results and their cost)."""
    timing = {k: extra.pop(k) for k in list(extra) if k.endswith("_seconds")}
    return {
        "skill": result.skill,
        "config": result.config.to_dict(),
        "episodes": len(result.episodes),
        "wall_seconds": result.wall_seconds,
        **timing,
        "env_steps": result.env_steps,
        "demo": result.demo,
        **({} if result.cost_to_go is None else {"cost_to_go": result.cost_to_go}),
        **extra,
    }


def write_skill_files(
    out_dir: str | os.PathLike[str],
    result: SkillResult,
    make_record: Callable[[], dict[str, Any]],
) -> tuple[Path, dict[str, Any]]:
    """Write ``SKILL.npz`` (agent) and ``SKILL.csv`` (curve) into ``out_dir``, then
    ``SKILL.json`` with ``make_record()``, last: it marks the skill as finished. The record is
    made after the agent is saved because evaluating a greedy agent draws from its generator,
    which the agent file holds. Returns the agent's path and the record."""
    out = Path(out_dir)
    path = out / f"{result.skill}.npz"
    result.agent.save(path)
    eps = result.episodes
    atomic_write_csv(
        out / f"{result.skill}.csv",
        SKILL_COLUMNS,
        zip(range(len(eps)), eps.returns, eps.lengths, eps.reward_per_step, strict=True),
    )
    record = make_record()
    atomic_write_json(out / f"{result.skill}.json", record)
    return path, record


def _evaluation(result: SkillResult, episodes: int) -> dict[str, Any]:
    """The learned policy and the hand-coded gait on the config's evaluation starts."""
    cfg, skill = result.config, result.skill
    t0 = time.perf_counter()
    starts = {**evaluation_starts(cfg), "seed": cfg.seed + EVAL_SEED_OFFSET}
    metrics = evaluate_skill(skill, result.agent, episodes, **starts).to_dict()
    starts["observation"] = "measured"  # the gait reads nothing but its step counter
    gait = evaluate_skill(skill, HandCodedSkill(skill), episodes, **starts).to_dict()
    return {
        "eval_wall_seconds": time.perf_counter() - t0,
        "metrics": metrics,
        "gait_metrics": gait,  # the hand-coded gait on the same evaluation starts
    }


def train_and_save(
    skill: str,
    config: dict[str, Any],
    out_dir: str,
    eval_episodes: int = 0,
    *,
    env_kwargs: dict[str, Any] | None = None,
    progress: Any = None,
) -> dict[str, Any]:
    """Worker job: train ``skill`` (``config`` as a dict), evaluate it (``eval_episodes`` > 0)
    and write its files (:func:`write_skill_files`); returns its record with ``"path"``.

    ``progress``: a queue that gets ``(skill, reward per step)`` after every episode (default:
    the queue of the :func:`~dexgrip.training.workers.worker_pool` this job runs in, if any).
    """
    cfg = SkillTrainingConfig.from_dict(config)
    progress = progress if progress is not None else progress_queue()

    def report(stats: EpisodeStats) -> None:
        if progress is not None:
            progress.put((skill, stats.return_ / max(stats.length, 1)))

    res = train_skill(skill, cfg, env_kwargs=env_kwargs, callback=report)

    def record() -> dict[str, Any]:
        return skill_record(res, **(_evaluation(res, eval_episodes) if eval_episodes else {}))

    path, rec = write_skill_files(out_dir, res, record)
    eps = res.episodes
    return {**rec, "path": str(path), "returns": eps.returns, "lengths": eps.lengths}


class SkillBars:
    """Progress bars of :func:`run_skill_jobs`: skills done (with the last one's success and
    drop rate) and episodes run (with each running skill's recent reward per step, read from
    the workers' ``queue``). A context manager; nothing shows with ``quiet``."""

    def __init__(self, total: int, done: int = 0, *, queue: Any = None, quiet: bool = False):
        self.queue = queue
        self.skills = tqdm(total=total, initial=done, desc="skills", unit="skill", disable=quiet)
        self.episodes = tqdm(desc="skill episodes", unit="ep", disable=quiet)
        self.recent: dict[str, list[float]] = {}

    def drain(self) -> None:
        """Read the queue's ``(skill, reward per step)`` reports into the episode bar."""
        if self.queue is None:
            return
        n = 0
        while True:
            try:
                skill, rps = self.queue.get_nowait()
            except queue_module.Empty:
                break
            self.recent.setdefault(skill, []).append(rps)
            del self.recent[skill][:-PROGRESS_WINDOW]
            n += 1
        if n:
            cells = ", ".join(f"{k} {sum(v) / len(v):.2f}" for k, v in self.recent.items())
            text = f"reward/step (last {PROGRESS_WINDOW}): {cells}"
            self.episodes.set_postfix_str(text, refresh=False)
            self.episodes.update(n)

    def finished(self, record: dict[str, Any]) -> None:
        """A skill's ``record`` is written: count it, show its evaluation."""
        self.recent.pop(record["skill"], None)
        m = record["metrics"]
        self.skills.set_postfix_str(
            f"{record['skill']}: success {m['success_rate']:.0%}, drops {m['drop_rate']:.0%}",
            refresh=False,
        )
        self.skills.update(1)

    def __enter__(self) -> SkillBars:
        return self

    def __exit__(self, *exc: object) -> None:
        self.episodes.close()
        self.skills.close()


def run_skill_jobs(
    configs: Mapping[str, SkillTrainingConfig],
    out_dir: str | os.PathLike[str],
    *,
    workers: int,
    eval_episodes: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    progress: Any = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    on_poll: Callable[[], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """Train every skill of ``configs`` with :func:`train_and_save` in ``workers`` spawned
    processes (one process is the same code), writing into ``out_dir``; returns skill -> its
    result.

    ``progress``: a queue for the workers (:func:`~dexgrip.training.workers.new_progress_queue`);
    ``on_poll()`` runs every :data:`POLL_S` seconds while jobs run, ``on_done(result)`` as
    each finishes.
    """
    kw = None if env_kwargs is None else dict(env_kwargs)
    results: dict[str, dict[str, Any]] = {}
    if not configs:
        return results
    with worker_pool(min(workers, len(configs)), progress=progress) as pool:
        futures = {
            pool.submit(
                train_and_save, s, c.to_dict(), str(out_dir), eval_episodes, env_kwargs=kw
            ): s
            for s, c in configs.items()
        }
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            if on_poll is not None:
                on_poll()
            for fut in done:
                results[futures[fut]] = fut.result()
                if on_done is not None:
                    on_done(results[futures[fut]])
    return {s: results[s] for s in configs}


def train_skills(
    skills: Iterable[str],
    configs: Mapping[str, SkillTrainingConfig] | None = None,
    *,
    out_dir: str | os.PathLike[str],
    workers: int = 2,
    env_kwargs: Mapping[str, Any] | None = None,
    eval_episodes: int = 0,
) -> dict[str, SkillResult]:
    """Train several skills in ``workers`` spawned processes (:func:`run_skill_jobs`).

    Each worker writes its skill's files into ``out_dir`` (:func:`write_skill_files`); the
    parent loads the agents back with :func:`dexgrip.agents.load_agent`. Skills without an
    entry in ``configs`` use :func:`default_config`; ``eval_episodes`` > 0 adds each skill's
    evaluation to its record. Returns skill -> :class:`SkillResult`, in the order of ``skills``.
    """
    names = list(skills)
    for s in names:
        skill_spec(s)
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate skills in {names}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    given = dict(configs or {})
    unknown = set(given) - set(names)
    if unknown:
        raise ValueError(f"configs for skills not being trained: {sorted(unknown)}")
    cfgs = {s: given.get(s) or default_config(s) for s in names}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    raw = run_skill_jobs(
        cfgs, out, workers=workers, eval_episodes=eval_episodes, env_kwargs=env_kwargs
    )
    results: dict[str, SkillResult] = {}
    for s in names:
        r = raw[s]
        agent = load_agent(r["path"])
        assert isinstance(agent, TabularAgent)
        eps = Episodes.from_lists(list(r["returns"]), list(r["lengths"]))
        results[s] = SkillResult(
            s,
            agent,
            eps,
            r["wall_seconds"],
            cfgs[s],
            r["env_steps"],
            r["demo"],
            Path(r["path"]),
            r.get("cost_to_go"),
        )
        logger.info("trained %s: %d episodes in %.0f s", s, len(eps), r["wall_seconds"])
    return results
