"""The main job: learn the eight skills, freeze them, learn the high level, evaluate.

:func:`run_pipeline` does, in a run folder (:mod:`dexgrip.training.run_folder`):

1. **Skills.** ``learned``: each skill is trained with
   :func:`dexgrip.training.skill_trainer.train_skill` in ``workers`` spawned processes (which
   die with the run, :mod:`~dexgrip.training.workers`) and evaluated greedily with
   ``evaluate_skill``; each finished skill is written at once (``skills/SKILL.npz``,
   ``SKILL.csv``, then ``SKILL.json`` last), so a resumed run trains only the skills that had
   not finished. ``hand-coded``: the gaits of
   :meth:`OptionSet.hand_coded`. Or a folder: an existing options folder is copied.
2. **Freeze** them into ``options/`` (an :class:`~dexgrip.hierarchy.OptionSet`) and load that
   folder back, so a fresh and a resumed run use the same bytes.
3. **High level.** SMDP Q-learning (:func:`~dexgrip.training.hierarchical.make_orient_agent`)
   on ``dexgrip/Orient-v0``, one episode at a time. Every ``checkpoint_every`` episodes the
   agent file (its generator included), the env's ``np_random`` state, the generators of the
   frozen skill agents (used for greedy tie-breaks) and the per-episode rows are written
   atomically to ``checkpoint/``. Each env reset restores the simulator from a keyframe, so
   these states are all a resumed run needs to continue exactly where the killed one stood.
   Every ``orient.check_every`` episodes a copy of the greedy policy is also run on
   ``orient.check_episodes`` fixed starts (env seeded with ``seed + CHECK_SEED_OFFSET``;
   :func:`~dexgrip.training.hierarchical.check_greedy`), for ``robust_after``.
4. **Evaluate** the greedy policy on ``eval_episodes`` new random orientations (env reseeded
   with ``seed + EVAL_SEED_OFFSET``), checkpointed the same way.
5. Write ``orient_agent.npz``, curves (CSV), plots (PNG) and ``summary.json``.

With the same config and seed, a run resumed after ``kill -9`` ends with the same summary and
curves as an uninterrupted one (``tests/training/test_pipeline.py``), wall times aside: every
budget counts actions or episodes, so the agents are the same bytes whatever the machine's load
and the number of worker processes.
"""

from __future__ import annotations

import copy
import json
import os
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip._atomic import jsonable
from dexgrip.constants import SKILLS
from dexgrip.training.config import ConfigError, PipelineConfig, dump_toml, resolve
from dexgrip.training.hierarchical import OrientEpisodes, robust_after
from dexgrip.training.run_folder import (
    RunFolder,
    RunFolderError,
    atomic_write_csv,
    atomic_write_json,
    atomic_write_text,
    get_rng_state,
    plot_high_level,
    plot_skill_curves,
    read_csv,
    read_json,
    set_rng_state,
)
from dexgrip.training.skill_eval import EVAL_SEED_OFFSET
from dexgrip.training.skill_trainer import (
    SKILL_COLUMNS,
    SkillBars,
    run_skill_jobs,
    train_and_save,
)
from dexgrip.training.workers import new_progress_queue

__all__ = [
    "CHECK_SEED_OFFSET",
    "EVAL_SEED_OFFSET",
    "ORIENT_COLUMNS",
    "SKILL_COLUMNS",
    "changed_defaults",
    "load_run_config",
    "run_pipeline",
    "summary_table",
    "write_run_config",
]

CHECK_SEED_OFFSET = 20_000
RANDOMIZED_SEED_OFFSET = 30_000  # the agents' generators in the randomised evaluation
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

Progress = Callable[..., Any]


# --- config in the run folder ----------------------------------------------------------------
def write_run_config(
    folder: RunFolder, cfg: PipelineConfig, resolved: dict[str, Any] | None = None
) -> None:
    """``config.toml`` (re-runnable layer) and ``config.json`` (layer + everything resolved;
    ``resolved``: ``cfg.to_dict()`` if the caller has it already)."""
    layer = cfg.layer()
    header = "dexgrip run config (resolved); rerun with: dexgrip run --config THIS_FILE"
    atomic_write_text(folder.path / "config.toml", dump_toml(layer, header))
    resolved = cfg.to_dict() if resolved is None else resolved
    atomic_write_json(folder.path / "config.json", {"layer": layer, "resolved": resolved})


def load_run_config(path: str | os.PathLike[str]) -> PipelineConfig:
    """The config a run folder was made with (from its ``config.json``)."""
    data = read_json(Path(path) / "config.json", "run config")
    if not isinstance(data, dict) or not isinstance(data.get("layer"), dict):
        raise RunFolderError(f"{Path(path) / 'config.json'}: not a dexgrip run config")
    try:
        return resolve(data["layer"], source=str(Path(path) / "config.json"))
    except ConfigError as exc:
        raise RunFolderError(str(exc)) from exc


def changed_defaults(path: str | os.PathLike[str], cfg: PipelineConfig) -> list[str]:
    """Keys (``"orient.symmetry"``) whose value in ``cfg``, resolved today, differs from what
    the run in ``path`` resolved when it started (its ``config.json``): defaults that changed
    since, or keys that did not exist then. Empty for a folder without a resolved config.

    ``config.json`` holds the run, orient and per-skill training settings, the ``[option]``
    overrides and what each option resolves to (``resolved_options``: a gait's own settings
    and cycle, a learned option's defaults), so a change of any of these is seen; a folder
    made before ``resolved_options`` existed is refused for that key."""
    data = read_json(Path(path) / "config.json", "run config")
    stored = data.get("resolved") if isinstance(data, dict) else None
    if not isinstance(stored, dict):
        return []
    today = json.loads(json.dumps(jsonable(cfg.to_dict())))  # as atomic_write_json wrote it
    return sorted(_differences(stored, today))


def _differences(a: Mapping[str, Any], b: Mapping[str, Any], prefix: str = "") -> list[str]:
    out: list[str] = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, Mapping) and isinstance(y, Mapping):
            out += _differences(x, y, f"{prefix}{key}.")
        elif key not in a or key not in b or x != y:
            out.append(f"{prefix}{key}")
    return out


# --- skills ----------------------------------------------------------------------------------
def _skill_job(
    skill: str,
    config: dict[str, Any],
    out_dir: str,
    eval_episodes: int,
    progress: Any = None,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Process-pool entry: train, evaluate and save one skill; returns its record
    (:func:`~dexgrip.training.skill_trainer.train_and_save`)."""
    return train_and_save(
        skill, config, out_dir, eval_episodes, env_kwargs=env_kwargs, progress=progress
    )


def _finished_skill(folder: RunFolder, skill: str) -> dict[str, Any] | None:
    meta = folder.skills_dir / f"{skill}.json"
    if not meta.is_file():
        return None
    if not (folder.skills_dir / f"{skill}.npz").is_file():
        raise RunFolderError(
            f"{meta}: skill marked finished but {skill}.npz is missing; delete {meta} to retrain it"
        )
    return read_json(meta, f"metrics of skill {skill}")


def check_options(cfg: PipelineConfig) -> None:
    """Fail before anything is written if the run's options cannot be built: ``[option]``
    values the options refuse (:class:`ConfigError` naming them), or an options folder that
    does not load (:class:`~dexgrip.hierarchy.OptionSetError` naming the file)."""
    from dexgrip.hierarchy import Option, OptionSet, OptionSetError

    term = dict(cfg.option)
    given = ", ".join(f"option.{k}={v!r}" for k, v in term.items()) or "[option]"
    try:
        if cfg.skills == "learned":
            for s in SKILLS:  # (the observation mode is check_skills_freezable's)
                Option(s, policy=None, **cfg.learned_option_kwargs(s, observation="measured"))
        elif cfg.skills == "hand-coded":
            OptionSet.hand_coded(**term)
        else:
            OptionSet.load(cfg.skills).with_termination(**term)
    except OptionSetError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{given}: {exc}; fix the value") from None
    if cfg.skills == "learned" and cfg.qualify_episodes:
        try:  # qualification compares every learned skill with its gait and may fall back to it
            OptionSet.hand_coded(**term)
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"{given}: the hand-coded gaits that qualification compares the learned skills "
                f"with (and falls back to) refuse it: {exc}; fix the value or set "
                "run.qualify_episodes=0"
            ) from None


def freezable_config(cfg: PipelineConfig, warn: Callable[[str], None] | None = None) -> Any:
    """``cfg``, or - if its skills' observation mode cannot be frozen into options and the
    user did not ask for that mode - ``cfg`` with ``skill.observation = "measured"`` (and a
    warning). An explicitly requested mode that cannot be frozen is a :class:`ConfigError`.
    """
    from dataclasses import replace

    check_options(cfg)  # an [option] value is not an observation problem
    try:
        check_skills_freezable(cfg)
        return cfg
    except ConfigError:
        asked = "observation" in cfg.skill or any(
            "observation" in v for v in cfg.per_skill.values()
        )
        if asked:
            raise
    fixed = replace(cfg, skill={**cfg.skill, "observation": "measured"})
    check_skills_freezable(fixed)
    if warn is not None:
        warn(
            "dexgrip: the skills' default observation cannot be frozen into options yet; "
            "learning them on the measured levels (skill.observation = 'measured')"
        )
    return fixed


def check_skills_freezable(cfg: PipelineConfig) -> None:
    """Fail before any training if the skills' agents could not be frozen into options.

    Builds an untrained agent of each distinct skill setup, freezes it into an OptionSet in a
    temporary folder and loads it back (what :func:`freeze_options` does after training).
    """
    import tempfile

    from dexgrip.hierarchy import Option, OptionSet, OptionSetError
    from dexgrip.training.skill_trainer import make_agent
    from dexgrip.training.skill_training_env import make_skill_env

    seen: set[str] = set()
    for s in SKILLS:
        sc = cfg.skill_config(s)
        mode = _mode(cfg, s)
        if mode in seen:
            continue
        seen.add(mode)
        kw = {"observation": mode} if mode != "measured" else {}
        env = make_skill_env(s, **kw)
        try:
            agent = make_agent(env, sc)
        finally:
            env.close()
        with tempfile.TemporaryDirectory() as tmp:
            try:
                opts = [  # frozen as learned_option freezes them, in this mode
                    Option(k, agent, **cfg.learned_option_kwargs(k, observation=mode))
                    for k in SKILLS
                ]
                OptionSet(opts).save(tmp)
                OptionSet.load(tmp)
            except (OptionSetError, TypeError, ValueError):
                raise ConfigError(
                    f"skill.observation = {mode!r}: agents trained on it cannot be frozen into "
                    "options by this dexgrip; use --set skill.observation=measured"
                ) from None


def train_skills_into(
    folder: RunFolder, cfg: PipelineConfig, *, quiet: bool = False
) -> dict[str, dict[str, Any]]:
    """Train the skills not yet finished in ``folder`` (parallel processes); all records."""
    folder.skills_dir.mkdir(parents=True, exist_ok=True)
    records = {s: r for s in SKILLS if (r := _finished_skill(folder, s)) is not None}
    todo = [s for s in SKILLS if s not in records]
    timing_path = folder.path / "timing.json"
    timing = read_json(timing_path) if timing_path.is_file() else {}
    spent = float(timing.get("skills_phase_seconds", 0.0))
    t0 = time.perf_counter()
    queue = None if quiet or not todo else new_progress_queue()
    bars = SkillBars(len(SKILLS), len(records), queue=queue, quiet=quiet)

    def finished(result: dict[str, Any]) -> None:
        rec = _finished_skill(folder, result["skill"])  # as a resumed run reads it
        assert rec is not None
        records[rec["skill"]] = rec
        bars.finished(rec)
        timing["skills_phase_seconds"] = spent + time.perf_counter() - t0
        atomic_write_json(timing_path, timing)

    with bars:
        run_skill_jobs(
            {s: cfg.skill_config(s) for s in todo},
            folder.skills_dir,
            workers=cfg.workers,
            eval_episodes=cfg.skill_eval_episodes,
            job=_skill_job,
            progress=queue,
            on_done=finished,
            on_poll=bars.drain,
        )
    return {s: records[s] for s in SKILLS}


def learned_option(skills_dir: Path, skill: str, cfg: PipelineConfig) -> Any:
    """The frozen option of a trained skill: ``Option(skill, agent,
    **cfg.learned_option_kwargs(skill))``: ``home_at_end=True``, the skill's observation mode,
    ``[option]``."""
    from dexgrip.agents import load_agent
    from dexgrip.hierarchy import Option

    agent = load_agent(skills_dir / f"{skill}.npz")
    return Option(skill, agent, **cfg.learned_option_kwargs(skill))


def freeze_options(folder: RunFolder, cfg: PipelineConfig) -> Any:
    """Write ``options/`` (once) and load it back.

    Learned options: :func:`learned_option`; hand-coded ones:
    :func:`~dexgrip.hierarchy.hand_coded_option` with ``cfg.option``.
    """
    from dexgrip.hierarchy import OptionSet

    manifest = folder.options_dir / "manifest.json"
    if not manifest.is_file():
        term = dict(cfg.option)
        if cfg.skills == "learned":
            opts = OptionSet([learned_option(folder.skills_dir, s, cfg) for s in SKILLS])
            if cfg.qualify_episodes:
                opts = _qualified(folder, opts, cfg)
        elif cfg.skills == "hand-coded":
            opts = OptionSet.hand_coded(**term)
        else:
            opts = OptionSet.load(cfg.skills)
            if term:
                opts = opts.with_termination(**term)
        opts.save(folder.options_dir)
    loaded = OptionSet.load(folder.options_dir)
    return loaded.with_termination(**cfg.option) if cfg.option else loaded


def _qualified(folder: RunFolder, opts: Any, cfg: PipelineConfig) -> Any:
    """Keep each learned skill only where it is better than its gait on one measure in the
    task and worse on none (:func:`dexgrip.training.qualify.qualify_options`); the report goes to
    ``options/qualification.json``.

    A skill whose own greedy evaluation dropped the ball in more than
    :data:`MAX_SKILL_DROP_RATE` of its episodes, and more often than its gait on the same
    starts, is not tried at all (a short in-context trial can be lucky). Skill records
    without the gait's evaluation (older runs) use the threshold alone.
    """
    from dataclasses import asdict

    from dexgrip.hierarchy import OptionSet, hand_coded_option
    from dexgrip.training.qualify import MIN_RUNS, qualify_options

    screened, rejected = [], {}
    for option in opts:
        meta = folder.skills_dir / f"{option.skill}.json"
        reason = screen_skill(read_json(meta, f"metrics of skill {option.skill}"))
        if reason is not None:
            screened.append(hand_coded_option(option.skill, **cfg.option))
            rejected[option.skill] = reason
        else:
            screened.append(option)
    candidates = OptionSet(screened)
    candidates.files = {s: f for s, f in opts.files.items() if s not in rejected}
    chosen, report = qualify_options(
        candidates,
        episodes=cfg.qualify_episodes,
        confirm_episodes=cfg.qualify_confirm_episodes,
        seed=cfg.seed + 7919,
        env_kwargs=cfg.orient.margins(),
        hand_overrides=dict(cfg.option),
    )
    folder.options_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_json(
        folder.options_dir / "qualification.json",
        {
            "episodes": cfg.qualify_episodes,
            "confirm_episodes": cfg.qualify_confirm_episodes,
            "min_runs": MIN_RUNS,
            "max_skill_drop_rate": MAX_SKILL_DROP_RATE,
            "screened_out": rejected,
            "skills": [
                {
                    "skill": r.skill,
                    "kept_learned": r.kept_learned,
                    "reason": r.reason,
                    "stages": [asdict(c) for c in r.stages],
                }
                for r in report
            ],
        },
    )
    return chosen


#: Learned skills whose own evaluation dropped the ball more often than this (and than their
#: gait on the same starts) are not tried.
MAX_SKILL_DROP_RATE = 0.1


def screen_skill(record: dict[str, Any]) -> dict[str, float] | None:
    """Why a trained skill (its ``skills/SKILL.json`` record) is not tried in context, or
    None: its evaluation dropped the ball in more than :data:`MAX_SKILL_DROP_RATE` of the
    episodes and more often than its gait on the same starts (``gait_metrics``; records
    without it use the threshold alone)."""
    drops = float(record.get("metrics", {}).get("drop_rate", 1.0))
    gait = record.get("gait_metrics")
    gait_drops = float(gait.get("drop_rate", 0.0)) if isinstance(gait, dict) else 0.0
    if drops > max(MAX_SKILL_DROP_RATE, gait_drops):
        return {"drop_rate": drops, "gait_drop_rate": gait_drops}
    return None


def _mode(cfg: PipelineConfig, skill: str) -> str:
    return str(getattr(cfg.skill_config(skill), "observation", "measured"))


# --- high level ------------------------------------------------------------------------------
def _option_rngs(options: Any) -> list[dict[str, Any] | None]:
    out: list[dict[str, Any] | None] = []
    for o in options:
        rng = getattr(o.policy, "rng", None)
        out.append(get_rng_state(rng) if isinstance(rng, np.random.Generator) else None)
    return out


def _restore_option_rngs(options: Any, states: list[Any]) -> None:
    for o, st in zip(options, states, strict=True):
        if st is not None:
            o.policy.rng = set_rng_state(st)


def _rows_of(res: Any) -> list[list[Any]]:
    return res.rows()


def _episodes_from_rows(rows: list[list[Any]]) -> Any:
    return OrientEpisodes.from_rows(rows)


def train_high_level(
    folder: RunFolder,
    cfg: PipelineConfig,
    options: Any,
    *,
    quiet: bool = False,
) -> tuple[Any, Any, Any, list[list[Any]], dict[str, float]]:
    """Train and evaluate the high level with checkpoints; ``(agent, train, eval, checks,
    timing)`` (``checks``: rows of :data:`CHECK_COLUMNS`)."""
    from tqdm.auto import tqdm

    from dexgrip.agents import load_agent
    from dexgrip.training.hierarchical import (
        check_greedy,
        evaluate_orient,
        make_orient_agent,
        make_orient_env,
        train_orient,
    )

    oc = cfg.orient
    env = make_orient_env(options, oc)
    base = env.unwrapped
    agent = make_orient_agent(env, oc)
    rows: dict[str, list[list[Any]]] = {"train": [], "eval": [], "checks": []}
    timing = {"orient_train_seconds": 0.0, "evaluate_seconds": 0.0, "check_seconds": 0.0}
    check_env: Any = None
    checks_on = oc.check_every > 0
    state = folder.load_checkpoint()
    if state is not None:
        try:
            agent = load_agent(
                state["agent_path"],
                observation_space=env.observation_space,
                action_space=env.action_space,
            )
            base.np_random = set_rng_state(state["env_rng"])
            _restore_option_rngs(options, state["option_rngs"])
            rows = {
                "train": list(state["rows"]["train"]),
                "eval": list(state["rows"]["eval"]),
                "checks": list(state["rows"].get("checks", [])),
            }
            timing.update(state.get("timing", {}))
            if "checks" not in state["rows"] and len(rows["train"]) >= oc.check_every > 0:
                checks_on = False  # a checkpoint from before the checks: a partial series
                print(  # would make robust_after look earlier than it was
                    f"{folder.checkpoint_dir}: made without greedy checks; resuming without "
                    "them (robust_after = null)",
                    file=sys.stderr,
                    flush=True,
                )
        except (KeyError, TypeError, ValueError) as exc:
            raise RunFolderError(
                f"{folder.checkpoint_dir}: cannot resume from this checkpoint ({exc}); delete "
                "the checkpoint folder to redo the high level, or rerun with --force"
            ) from exc

    def checkpoint() -> None:
        step = len(rows["train"]) + len(rows["eval"])
        folder.save_checkpoint(
            {
                "step": step,
                "phase": "eval" if rows["eval"] else "train",
                "env_rng": get_rng_state(base.np_random),
                "option_rngs": _option_rngs(options),
                "rows": rows,
                "timing": timing,
            },
            agent,
        )

    try:
        for phase, total, seed in (
            ("train", oc.episodes, cfg.seed),
            ("eval", oc.eval_episodes, cfg.seed + EVAL_SEED_OFFSET),
        ):
            done = len(rows[phase])
            key = "orient_train_seconds" if phase == "train" else "evaluate_seconds"
            bar = tqdm(
                total=total,
                initial=done,
                desc="high level" if phase == "train" else "evaluate",
                unit="ep",
                disable=quiet,
            )
            try:
                for i in range(done, total):
                    t0 = time.perf_counter()
                    fn = train_orient if phase == "train" else evaluate_orient
                    res = fn(env, agent, 1, seed=seed if i == 0 else None)
                    rows[phase].extend(_rows_of(res))
                    timing[key] += time.perf_counter() - t0
                    due = checks_on and ((i + 1) % oc.check_every == 0 or i + 1 == total)
                    if phase == "train" and due:
                        if check_env is None:
                            check_env = make_orient_env(options, oc)
                        t0 = time.perf_counter()
                        # the check's own copy of the options: their generators stay untouched
                        check_env.unwrapped.option_set = copy.deepcopy(base.option_set)
                        result = check_greedy(
                            check_env, agent, oc.check_episodes, seed=cfg.seed + CHECK_SEED_OFFSET
                        )
                        rows["checks"].append([i + 1, *result])
                        timing["check_seconds"] += time.perf_counter() - t0
                    recent = rows[phase][-10:]
                    bar.set_postfix(
                        success=f"{np.mean([r[3] for r in recent]):.0%}",
                        hl=recent[-1][0],
                        ll=recent[-1][1],
                        refresh=False,
                    )
                    bar.update(1)
                    if (i + 1) % cfg.checkpoint_every == 0 or i + 1 == total:
                        checkpoint()
            finally:
                bar.close()
        if not rows["train"] and not rows["eval"]:
            checkpoint()
    finally:
        env.close()
        if check_env is not None:
            check_env.close()
    train, evaluation = _episodes_from_rows(rows["train"]), _episodes_from_rows(rows["eval"])
    return agent, train, evaluation, rows["checks"], timing


def evaluate_randomized(
    folder: RunFolder, cfg: PipelineConfig, options: Any, agent: Any, *, quiet: bool = False
) -> tuple[dict[str, Any] | None, float]:
    """The greedy high level on ``randomize.episodes`` randomised grippers with the ``[randomize]``
    sensors; writes ``curves/orient_eval_randomized.csv`` and each episode's drawn gripper
    (``curves/randomized_physics.jsonl``); returns the summary (None when switched off) and
    the wall seconds it took."""
    from tqdm.auto import tqdm

    from dexgrip.training.hierarchical import evaluate_orient, make_orient_env

    if not cfg.randomized_evaluation or cfg.randomized_episodes == 0:
        return None, 0.0
    # fresh generators from the run's seed: the result depends on the learned tables and the
    # seed, not on how many draws training and the first evaluation (or a resume) made
    seed = cfg.seed + RANDOMIZED_SEED_OFFSET
    options = copy.deepcopy(options)
    for k, option in enumerate(options):
        if isinstance(getattr(option.policy, "rng", None), np.random.Generator):
            option.policy.rng = np.random.default_rng(seed + 1 + k)
    agent = copy.deepcopy(agent)
    if isinstance(getattr(agent, "rng", None), np.random.Generator):
        agent.rng = np.random.default_rng(seed)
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
            rows.extend(_rows_of(evaluate_orient(env, agent, 1, seed=start)))
            physics.append(json.dumps(jsonable(env.unwrapped.physics)))
    finally:
        env.close()
    result = _episodes_from_rows(rows)
    folder.curves_dir.mkdir(exist_ok=True)
    _orient_csv(folder.curves_dir / "orient_eval_randomized.csv", result)
    atomic_write_text(folder.curves_dir / "randomized_physics.jsonl", "\n".join(physics) + "\n")
    return {
        **result.summary(),
        "sensors": cfg.evaluation_sensors,
        "ranges": cfg.physics_ranges().to_dict(),
    }, time.perf_counter() - t0


# --- outputs ---------------------------------------------------------------------------------
def _orient_csv(path: Path, rows: Any) -> None:
    atomic_write_csv(path, ORIENT_COLUMNS, [[k, *r] for k, r in enumerate(_rows_of(rows))])


def write_plots(folder: RunFolder, *, block: int = 25) -> list[Path]:
    """``plots/skills.png`` (Fig. 5 style) and ``plots/fig7.png`` from the folder's CSVs."""
    out: list[Path] = []
    skill_csvs = {s: folder.skills_dir / f"{s}.csv" for s in SKILLS}
    skill_csvs = {s: p for s, p in skill_csvs.items() if p.is_file()}
    if skill_csvs:
        curves = {s: read_csv(p) for s, p in skill_csvs.items()}
        out.append(plot_skill_curves(curves, folder.plots_dir / "skills.png", block=block))
    train = folder.curves_dir / "orient_train.csv"
    if train.is_file():
        out.append(plot_high_level({"": read_csv(train)}, folder.plots_dir / "fig7.png"))
    return out


def _skill_summary(records: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    out = {}
    for s, r in records.items():
        out[s] = {
            **dict(r["metrics"]),
            "gait_drop_rate": (r.get("gait_metrics") or {}).get("drop_rate"),
            "train_episodes": r["episodes"],
            "wall_seconds": r["wall_seconds"],
            "env_steps": r["env_steps"],
        }
    return out


def run_pipeline(
    out_dir: str | os.PathLike[str],
    config: PipelineConfig | None = None,
    *,
    resume: bool = False,
    force: bool = False,
    quiet: bool = False,
    command: str = "dexgrip run",
    plots: bool = True,
    on_start: Callable[[Path], None] | None = None,
) -> dict[str, Any]:
    """Run the main job into ``out_dir`` (see the module docstring); returns the summary.

    ``resume`` continues the run in ``out_dir`` with its own config (``config`` must then be
    ``None`` or equal); ``force`` reuses a non-empty folder from scratch. Without either a
    non-empty folder is refused (:class:`RunFolderError`) and nothing in it is touched; nor is
    anything written when the config or the options are bad, or when a resume would fail on
    a file the earlier run left (:func:`check_resumable`). The folder is locked for the whole
    run (:meth:`RunFolder.lock`): a second writer gets
    :class:`~dexgrip.training.run_folder.RunFolderBusy`. ``on_start(folder)`` is called once
    the checks passed and the folder is in use.
    """
    folder = RunFolder(out_dir)
    t_start = time.perf_counter()
    if resume:
        folder.prepare(resume=True)  # a run folder at all? (reads only)
    else:
        cfg = config or PipelineConfig()
        if cfg.skills == "learned":
            cfg = freezable_config(cfg, warn=lambda m: print(m, file=sys.stderr, flush=True))
        else:
            check_options(cfg)
        resolved = cfg.to_dict()  # before the folder is touched: this builds every option
    with folder.lock():  # one writer per folder, for the whole run
        if resume:
            cfg, command, spent = _accept_resume(folder, config, command)
        else:
            folder.prepare(force=force)
            write_run_config(folder, cfg, resolved)
            spent = 0.0
        folder.write_meta(command, "running", wall_seconds=spent)
        if on_start is not None:
            on_start(folder.path)
        return _run_phases(folder, cfg, command, spent, t_start, quiet=quiet, plots=plots)


def _accept_resume(
    folder: RunFolder, config: PipelineConfig | None, command: str
) -> tuple[PipelineConfig, str, float]:
    """Check everything a resume of ``folder`` will read before anything is written (a refused
    resume leaves the folder, its ``run.json`` included, as it was); then remove the killed
    run's temporaries. Returns ``(config, command, wall seconds spent so far)``."""
    stored = load_run_config(folder.path)
    if config is not None and config.skills == "learned":
        config = freezable_config(config)
    if config is not None and config != stored:
        raise RunFolderError(
            f"{folder.path} was made with another config; resume without config flags or "
            "start a new run with another --out"
        )
    changed = changed_defaults(folder.path, stored)
    if changed:
        shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more" if changed[4:] else "")
        raise RunFolderError(
            f"{folder.path} was started by a dexgrip with other defaults ({shown}: today "
            "they resolve differently or did not exist then), so a resumed run would mix "
            "two configs; finish it with "
            "the version that started it, or start anew: dexgrip run --config "
            f"{folder.path}/config.toml --out NEW_FOLDER"
        )
    check_resumable(folder, stored)
    folder.clean_temporaries()  # only now: a refused resume leaves the folder untouched
    meta = folder.check()
    return stored, str(meta.get("command", command)), float(meta.get("wall_seconds", 0.0))


def check_resumable(folder: RunFolder, cfg: PipelineConfig) -> None:
    """:class:`RunFolderError` naming the file if a resume of ``folder`` would fail on what
    the killed run left: a finished skill's record, ``timing.json``, the frozen options, the
    high-level checkpoint and its agent file (all read, nothing written)."""
    from dexgrip.agents import AgentFileError, load_agent
    from dexgrip.hierarchy import OptionSet, OptionSetError

    if cfg.skills == "learned":
        for s in SKILLS:
            _finished_skill(folder, s)
        timing = folder.path / "timing.json"
        if timing.is_file() and not isinstance(read_json(timing, "timing"), dict):
            raise RunFolderError(f"{timing}: not a timing record; delete it")
    if (folder.options_dir / "manifest.json").is_file():
        try:
            OptionSet.load(folder.options_dir)
        except OptionSetError as exc:
            raise RunFolderError(
                f"{exc}; delete {folder.options_dir} to freeze the options again"
            ) from None
    state = folder.load_checkpoint()
    if state is not None:
        try:
            load_agent(state["agent_path"])
        except AgentFileError as exc:
            raise RunFolderError(
                f"{exc}; delete {folder.checkpoint_dir} to redo the high level, or rerun "
                "with --force"
            ) from None


def _run_phases(
    folder: RunFolder,
    cfg: PipelineConfig,
    command: str,
    spent: float,
    t_start: float,
    *,
    quiet: bool,
    plots: bool,
) -> dict[str, Any]:
    """The phases of :func:`run_pipeline` in a checked, locked folder; returns the summary."""
    from dexgrip.agents import load_agent

    control_period = 0.2
    skill_records: dict[str, dict[str, Any]] = {}
    if cfg.skills == "learned":
        skill_records = train_skills_into(folder, cfg, quiet=quiet)
    options = freeze_options(folder, cfg)
    agent, train, evaluation, checks, timing = train_high_level(folder, cfg, options, quiet=quiet)
    agent.save(folder.agent_path)
    # the agent as saved: an SMDP agent's in-memory plan can break ties otherwise than the
    # plan its file rebuilds, and a resumed run has only the file
    saved = load_agent(
        folder.agent_path,
        observation_space=agent.observation_space,
        action_space=agent.action_space,
    )
    randomized, randomized_seconds = evaluate_randomized(folder, cfg, options, saved, quiet=quiet)
    folder.curves_dir.mkdir(exist_ok=True)
    _orient_csv(folder.curves_dir / "orient_train.csv", train)
    _orient_csv(folder.curves_dir / "orient_eval.csv", evaluation)
    if checks:
        atomic_write_csv(folder.curves_dir / "orient_checks.csv", CHECK_COLUMNS, checks)
    if skill_records:
        atomic_write_csv(
            folder.curves_dir / "skills.csv",
            ("skill", *SKILL_COLUMNS),
            (
                [s, *row]
                for s in SKILLS
                for row in zip(*read_csv(folder.skills_dir / f"{s}.csv").values(), strict=True)
            ),
        )
    ev = evaluation.summary()
    phase_timing = read_json(folder.path / "timing.json") if skill_records else {}
    skills_steps = sum(int(r["env_steps"]) for r in skill_records.values())
    orient_steps = int(train.low_level_actions.sum())
    phases = (
        float(phase_timing.get("skills_phase_seconds", 0.0))
        + timing["orient_train_seconds"]
        + timing["check_seconds"]
        + timing["evaluate_seconds"]
        + randomized_seconds
    )
    # a killed segment's time counts up to its last checkpoint (the phase timers are saved)
    wall = max(spent + time.perf_counter() - t_start, phases)
    summary: dict[str, Any] = {
        "success_rate": ev["success_rate"],
        "median_high_level_actions": ev["median_high_level_actions"],
        "median_low_level_actions": ev["median_low_level_actions"],
        "drop_rate": ev["drop_rate"],
        "true_success_rate": ev["true_success_rate"],
        "randomized": randomized,
        "wall_seconds": wall,
        "robust_after": robust_after(checks, cfg.orient.check_episodes),
        "greedy_checks": len(checks),
        "stable_after": train.stable_after,
        "last_policy_change": train.last_change,
        "eval_episodes": len(evaluation),
        "train_episodes": len(train),
        "train": train.summary(),
        "skills_source": cfg.skills,
        "options": {o.skill: o.source for o in options},
        "mirror_symmetry": bool(getattr(agent, "symmetries", ())),  # orient.symmetry applied
        "skills": _skill_summary(skill_records),
        "timing": {
            "skills_wall_seconds": float(phase_timing.get("skills_phase_seconds", 0.0)),
            "skills_train_seconds": {s: r["wall_seconds"] for s, r in skill_records.items()},
            "orient_train_seconds": timing["orient_train_seconds"],
            "check_seconds": timing["check_seconds"],
            "evaluate_seconds": timing["evaluate_seconds"],
            "randomized_evaluate_seconds": randomized_seconds,
            "skills_env_steps": skills_steps,
            "orient_env_steps": orient_steps,
            "control_period_s": control_period,
            "skills_gripper_seconds": skills_steps * control_period,
            "orient_gripper_seconds": orient_steps * control_period,
        },
        "seed": cfg.seed,
    }
    atomic_write_json(folder.summary_path, summary)
    if plots:
        try:
            write_plots(folder)
        except ImportError:
            if not quiet:
                print(
                    'dexgrip: no plots (matplotlib is missing: pip install "dexgrip[plot]"); '
                    f"the curves are in {folder.curves_dir}",
                    file=sys.stderr,
                )
    folder.write_meta(command, "done", wall_seconds=wall)
    return summary


RESULT_KEYS = (
    "success_rate",
    "median_high_level_actions",
    "median_low_level_actions",
    "drop_rate",
    "robust_after",
    "stable_after",
    "last_policy_change",
    "wall_seconds",
)
PAPER = {
    "success_rate": "-",
    "median_high_level_actions": "~12",
    "median_low_level_actions": "~60",
    "drop_rate": "~0.005",
    "robust_after": "~15 (robust)",
    "stable_after": "-",
    "last_policy_change": "~50 (converged)",
    "wall_seconds": "36000 (hardware)",
}


def _rate(value: Any) -> str:
    return "-" if value is None else f"{value:.1%}"


def _truth_lines(summary: Mapping[str, Any]) -> list[str]:
    """True success beside the declared one, and the randomised evaluation if there was one."""
    lines = [f"{'true_success_rate':<28} {_rate(summary.get('true_success_rate')):>12} {'-':>18}"]
    r = summary.get("randomized")
    if r:
        lines += [
            "",
            f"randomized grippers, {r['sensors']} sensors, {r['episodes']} starts: success "
            f"{_rate(r['success_rate'])} declared / {_rate(r['true_success_rate'])} true, "
            f"drops {r['drop_rate']:.3f} per attempt, median "
            f"{r['median_low_level_actions']:g} low-level actions",
        ]
    return lines


def summary_table(summary: Mapping[str, Any]) -> str:
    """The headline numbers beside the paper's, as a plain-text table (plus per-skill rows)."""
    lines = [f"{'metric':<28} {'this run':>12} {'paper':>18}", "-" * 60]
    for k in RESULT_KEYS:
        v = summary.get(k)
        if k in ("success_rate", "drop_rate") and v is not None:
            cell = f"{v:.1%}" if k == "success_rate" else f"{v:.3f}"
        elif isinstance(v, float):
            cell = f"{v:.1f}"
        elif v is None and k == "robust_after":
            cell = "never" if summary.get("greedy_checks") else "no checks"
        elif v is None and k == "stable_after":
            few = summary.get("train_episodes", 0) < OrientEpisodes.STABLE_WINDOW
            cell = "too few episodes" if few else "never"
        else:
            cell = str(v)
        lines.append(f"{k:<28} {cell:>12} {PAPER[k]:>18}")
    lines += _truth_lines(summary)
    skills = summary.get("skills") or {}
    used = summary.get("options") or {}
    if skills:
        lines += [
            "",
            f"{'skill':<14} {'success':>8} {'drops':>6} {'(gait)':>6} {'progress/act':>13}"
            f" {'train s':>8}  frozen",
        ]
        for s, m in skills.items():
            frozen = {"agent": "learned", "hand_coded": "gait"}.get(used.get(s, ""), "")
            gait = m.get("gait_drop_rate")
            gait_cell = "-" if gait is None else f"{gait:.0%}"
            lines.append(
                f"{s:<14} {m['success_rate']:>8.0%} {m['drop_rate']:>6.0%} {gait_cell:>6} "
                f"{m['progress_per_action']:>9.2f} {m['unit']:<3} {m['wall_seconds']:>8.1f}"
                f"  {frozen}"
            )
    return "\n".join(line.rstrip() for line in lines)
