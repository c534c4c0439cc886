"""The main job: learn the eight skills, freeze them, learn the high level, evaluate.

:func:`run_pipeline` checks the config (:mod:`~dexgrip.training.preflight`), then runs, in a
locked run folder (:mod:`dexgrip.training.run_folder`), these phases:

1. **Skills** (:func:`train_skills_into`). ``learned``: each skill is trained with
   :func:`dexgrip.training.skill_trainer.train_skill` in ``workers`` spawned processes (which die
   with the run, :mod:`~dexgrip.training.workers`) and evaluated greedily with
   ``evaluate_skill``; each finished skill is written at once (``skills/SKILL.npz``,
   ``SKILL.csv``, then ``SKILL.json`` last), so a resumed run trains only the skills that had
   not finished. ``hand-coded``: the gaits of :meth:`OptionSet.hand_coded`. Or a folder: an
   existing options folder is copied.
2. **Freeze** them into ``options/``, after qualification of the learned ones
   (:mod:`~dexgrip.training.freezing`).
3. **High level**: SMDP Dyna-Q (``orient.algorithm``) with checkpoints and greedy checks, then
   the greedy evaluation on ``eval_episodes`` new random orientations (tasks seeded one by one from
   ``seed + EVAL_SEED_OFFSET``, run in ``workers`` processes: :mod:`~dexgrip.training.tasks`)
   and on randomised grippers (:mod:`~dexgrip.training.high_level`).
4. **Outputs**: ``orient_agent.npz``, curves (CSV), plots (PNG) and ``summary.json``
   (:mod:`~dexgrip.training.summary`).

With the same config and seed, a run resumed after ``kill -9`` ends with the same summary and
curves as an uninterrupted one (``tests/training/test_pipeline.py``), wall times aside: every
budget counts actions or episodes, so the agents are the same bytes whatever the machine's load
and the number of worker processes.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dexgrip.agents import AgentFileError, load_agent
from dexgrip.constants import SKILLS
from dexgrip.hierarchy import OptionSet, OptionSetError
from dexgrip.training.config import PipelineConfig
from dexgrip.training.freezing import (
    MAX_SKILL_DROP_RATE,
    freeze_options,
    learned_option,
    screen_skill,
)
from dexgrip.training.high_level import (
    CHECK_COLUMNS,
    CHECK_SEED_OFFSET,
    EVAL_SEED_OFFSET,
    ORIENT_COLUMNS,
    HighLevelResult,
    evaluate_randomized,
    train_high_level,
)
from dexgrip.training.machine_speed import physics_speed
from dexgrip.training.preflight import check_options, check_skills_freezable, freezable_config
from dexgrip.training.run_config import changed_defaults, load_run_config, write_run_config
from dexgrip.training.run_folder import (
    RunFolder,
    RunFolderError,
    atomic_write_json,
    read_json,
)
from dexgrip.training.skill_trainer import SkillBars, run_skill_jobs
from dexgrip.training.summary import (
    PAPER,
    RESULT_KEYS,
    SKILL_COLUMNS,
    build_summary,
    phase_seconds,
    summary_table,
    write_curves,
    write_plots,
)
from dexgrip.training.tasks import task_pool
from dexgrip.training.workers import new_progress_queue

__all__ = [
    "CHECK_COLUMNS",
    "CHECK_SEED_OFFSET",
    "EVAL_SEED_OFFSET",
    "MAX_SKILL_DROP_RATE",
    "ORIENT_COLUMNS",
    "PAPER",
    "RESULT_KEYS",
    "SKILL_COLUMNS",
    "changed_defaults",
    "check_options",
    "check_resumable",
    "check_skills_freezable",
    "evaluate_randomized",
    "freezable_config",
    "freeze_options",
    "learned_option",
    "load_run_config",
    "read_phase_timing",
    "run_pipeline",
    "screen_skill",
    "summary_table",
    "train_high_level",
    "train_skills_into",
    "write_plots",
    "write_run_config",
]

logger = logging.getLogger(__name__)


# --- skills ----------------------------------------------------------------------------------
def _finished_skill(folder: RunFolder, skill: str) -> dict[str, Any] | None:
    meta = folder.skills_dir / f"{skill}.json"
    if not meta.is_file():
        return None
    if not (folder.skills_dir / f"{skill}.npz").is_file():
        raise RunFolderError(
            f"{meta}: skill marked finished but {skill}.npz is missing; delete {meta} to retrain it"
        )
    return read_json(meta, f"metrics of skill {skill}")


def read_phase_timing(folder: RunFolder) -> dict[str, float]:
    """The folder's ``timing.json`` (phase -> wall seconds; ``{}`` before it exists), or
    :class:`RunFolderError` naming it when it is not such a record."""
    path = folder.timing_path
    if not path.is_file():
        return {}
    timing = read_json(path, "timing")
    if not isinstance(timing, dict) or not all(_seconds(v) for v in timing.values()):
        raise RunFolderError(f"{path}: not a record of phase -> seconds >= 0; delete it")
    return timing


def _seconds(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value < math.inf


def train_skills_into(
    folder: RunFolder, cfg: PipelineConfig, *, quiet: bool = False
) -> dict[str, dict[str, Any]]:
    """Train the skills not yet finished in ``folder`` (parallel processes); all records."""
    folder.skills_dir.mkdir(parents=True, exist_ok=True)
    records = {s: r for s in SKILLS if (r := _finished_skill(folder, s)) is not None}
    todo = [s for s in SKILLS if s not in records]
    timing = read_phase_timing(folder)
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
        atomic_write_json(folder.timing_path, timing)

    with bars:
        run_skill_jobs(
            {s: cfg.skill_config(s) for s in todo},
            folder.skills_dir,
            workers=cfg.workers,
            eval_episodes=cfg.skill_eval_episodes,
            progress=queue,
            on_done=finished,
            on_poll=bars.drain,
        )
    return {s: records[s] for s in SKILLS}


# --- the run ---------------------------------------------------------------------------------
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
        cfg = _checked_config(config or PipelineConfig())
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
        summary = _run_phases(folder, cfg, spent, t_start, quiet=quiet)
        _finish(folder, summary, command, quiet=quiet, plots=plots)
        return summary


def _checked_config(cfg: PipelineConfig) -> PipelineConfig:
    """``cfg`` (learned skills: on a freezable observation mode) once its options build."""
    if cfg.skills == "learned":
        return freezable_config(cfg, warn=logger.warning)
    check_options(cfg)
    return cfg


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
    if cfg.skills == "learned":
        for s in SKILLS:
            _finished_skill(folder, s)
    read_phase_timing(folder)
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


def _save_high_level_agent(folder: RunFolder, high_level: HighLevelResult) -> Any:
    """Write ``orient_agent.npz`` and return the agent as saved: an SMDP agent's in-memory
    plan can break ties otherwise than the plan its file rebuilds, and a resumed run has
    only the file."""
    agent = high_level[0]
    agent.save(folder.agent_path)
    return load_agent(
        folder.agent_path,
        observation_space=agent.observation_space,
        action_space=agent.action_space,
    )


def _freeze_timed(folder: RunFolder, cfg: PipelineConfig) -> OptionSet:
    """:func:`freeze_options`; the wall seconds it took to write them (qualification
    included) go to ``timing.json`` as ``freeze_phase_seconds``, once."""
    timing = read_phase_timing(folder)
    fresh = not (folder.options_dir / "manifest.json").is_file()
    t0 = time.perf_counter()
    options = freeze_options(folder, cfg)
    if fresh:
        timing["freeze_phase_seconds"] = time.perf_counter() - t0
        atomic_write_json(folder.timing_path, timing)
    return options


def _run_phases(
    folder: RunFolder, cfg: PipelineConfig, spent: float, t_start: float, *, quiet: bool
) -> dict[str, Any]:
    """The phases of :func:`run_pipeline` in a checked, locked folder; returns the summary."""
    speed_at_start = physics_speed()
    skill_records: dict[str, dict[str, Any]] = {}
    if cfg.skills == "learned":
        skill_records = train_skills_into(folder, cfg, quiet=quiet)
    options = _freeze_timed(folder, cfg)
    with task_pool(cfg.workers) as pool:  # the evaluations' tasks
        high_level = train_high_level(folder, cfg, options, quiet=quiet, pool=pool)
        saved = _save_high_level_agent(folder, high_level)
        randomized = evaluate_randomized(folder, cfg, options, saved, quiet=quiet, pool=pool)
    write_curves(folder, high_level, skill_records)
    phase_timing = read_phase_timing(folder)
    speed = {"start": speed_at_start, "end": physics_speed()}
    summary = build_summary(
        cfg, options, high_level, skill_records, randomized, phase_timing, speed, wall_seconds=0.0
    )  # the run's wall time, known only now that the phase timers are in the summary:
    # a killed segment's time counts up to its last checkpoint (the phase timers are saved)
    wall = max(spent + time.perf_counter() - t_start, phase_seconds(summary["timing"]))
    return {**summary, "wall_seconds": wall}


def _finish(
    folder: RunFolder, summary: dict[str, Any], command: str, *, quiet: bool, plots: bool
) -> None:
    """``summary.json``, the plots (unless matplotlib is missing) and ``run.json``: done."""
    atomic_write_json(folder.summary_path, summary)
    if plots:
        try:
            write_plots(folder)
        except ImportError:
            if not quiet:
                logger.warning(
                    'dexgrip: no plots (matplotlib is missing: pip install "dexgrip[plot]"); '
                    "the curves are in %s",
                    folder.curves_dir,
                )
    folder.write_meta(command, "done", wall_seconds=summary["wall_seconds"])
