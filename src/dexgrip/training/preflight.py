"""Checks before a run writes anything: its options can be built, and its learned skills can
be frozen into options once trained.

An :class:`~dexgrip.hierarchy.OptionSet` takes a skill agent only in an observation mode it
has a space for (``SKILL_OBSERVATION_SPACES``: what ``OptionSet.load`` feeds the agent file),
and a learned option in that mode must accept the run's ``[option]`` settings; both are
checked directly, without training or saving anything.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from dexgrip.constants import SKILLS
from dexgrip.envs.observations import COMMANDED_VIEWS
from dexgrip.hierarchy import Option, OptionSet, OptionSetError
from dexgrip.hierarchy.options import SKILL_OBSERVATION_SPACES, SettingsOnlyPolicy
from dexgrip.training.config import ConfigError, PipelineConfig, SkillOverrides
from dexgrip.training.hierarchical import OrientTrainingConfig
from dexgrip.training.in_task import task_option_settings

__all__ = ["check_options", "check_skills_freezable", "freezable_config"]


def _given(cfg: PipelineConfig) -> str:
    """The ``[option]`` values as the user gave them, for an error message."""
    return ", ".join(f"option.{k}={v!r}" for k, v in cfg.option.items()) or "[option]"


def check_options(cfg: PipelineConfig) -> None:
    """Fail before anything is written if the run's options cannot be built: ``[option]``
    values the options refuse (:class:`ConfigError` naming them), or an options folder that
    does not load (:class:`~dexgrip.hierarchy.OptionSetError` naming the file)."""
    term = dict(cfg.option)
    try:
        if cfg.skills == "learned":
            for s in SKILLS:  # (the observation mode is check_skills_freezable's)
                kwargs = cfg.learned_option_kwargs(s, observation="measured")
                Option(s, policy=SettingsOnlyPolicy(), **kwargs)
        elif cfg.skills == "hand-coded":
            OptionSet.hand_coded(**term)
        else:
            OptionSet.load(cfg.skills).with_termination(**term)
    except OptionSetError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{_given(cfg)}: {exc}; fix the value") from None
    _check_min_visits(cfg)
    _check_in_task(cfg)
    if cfg.skills == "learned" and cfg.qualify_episodes:
        try:  # qualification compares every learned skill with its gait and may fall back to it
            OptionSet.hand_coded(**term)
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"{_given(cfg)}: the hand-coded gaits that qualification compares the learned "
                f"skills with (and falls back to) refuse it: {exc}; fix the value or set "
                "run.qualify_episodes=0"
            ) from None


def _check_min_visits(cfg: PipelineConfig) -> None:
    """``run.min_visits`` weighs learned agents against their gaits by the commanded levels:
    it needs learned skills that observe them."""
    if not cfg.min_visits:
        return
    if cfg.skills != "learned":
        raise ConfigError(
            f"run.min_visits = {cfg.min_visits} applies to learned skills, but run.skills = "
            f"{cfg.skills!r}; set run.skills = 'learned' or run.min_visits = 0"
        )
    modes = {s: str(cfg.skill_config(s).observation) for s in SKILLS}
    other = {s: m for s, m in modes.items() if m not in COMMANDED_VIEWS}
    if other:
        skill, mode = next(iter(other.items()))
        raise ConfigError(
            f"run.min_visits = {cfg.min_visits} follows the gaits by the commanded levels, but "
            f"skill {skill} observes {mode!r}; set skill.observation = 'both' (or 'sensed') "
            "or run.min_visits = 0"
        )


def _check_in_task(cfg: PipelineConfig) -> None:
    """Skills that learn in the task (``objective = "task"``) learn as the options that
    ``learned_defaults`` makes, in the task of the default ``[orient]`` margins: a run that
    freezes them into other options, or judges them in another task, is refused."""
    if cfg.skills != "learned":
        return
    defaults = OrientTrainingConfig().margins()
    margins = [f"orient.{k}" for k, v in cfg.orient.margins().items() if v != defaults[k]]
    for skill in SKILLS:
        scfg = cfg.skill_config(skill)
        if scfg.objective != "task":
            continue
        trained = task_option_settings(skill, scfg.observation)
        kwargs = {**cfg.learned_option_kwargs(skill), "min_visits": 0}
        frozen = Option(skill, SettingsOnlyPolicy(), **kwargs).settings()
        changed = [f"option.{k}" for k in frozen if frozen[k] != trained[k]] + margins
        if changed:
            raise ConfigError(
                f"skill {skill} learns in the task (objective = 'task') as the default option "
                f"in the default task, but the run changes {', '.join(changed)}; leave them at "
                "their defaults or set objective = 'skill'"
            )


def _observation_modes(cfg: PipelineConfig) -> list[str]:
    """The distinct observation modes of the run's skills, in paper order."""
    modes = [str(getattr(cfg.skill_config(s), "observation", "measured")) for s in SKILLS]
    return list(dict.fromkeys(modes))


def check_skills_freezable(cfg: PipelineConfig) -> None:
    """Fail before any training if the skills' agents could not be frozen into options
    (:class:`ConfigError`): a mode the OptionSet has no agent space for, or learned options
    that refuse that mode with the run's ``[option]``."""
    for mode in _observation_modes(cfg):
        try:
            if mode not in SKILL_OBSERVATION_SPACES:
                raise ValueError(f"no skill agent space for observation {mode!r}")
            for k in SKILLS:  # as freeze_options builds them, in this mode
                Option(k, SettingsOnlyPolicy(), **cfg.learned_option_kwargs(k, observation=mode))
        except (OptionSetError, TypeError, ValueError):
            raise ConfigError(
                f"skill.observation = {mode!r}: agents trained on it cannot be frozen into "
                "options by this dexgrip; use --set skill.observation=measured"
            ) from None


def freezable_config(
    cfg: PipelineConfig, warn: Callable[[str], None] | None = None
) -> PipelineConfig:
    """``cfg``, or - if its skills' observation mode cannot be frozen into options and the
    user did not ask for that mode - ``cfg`` with ``skill.observation = "measured"`` (and a
    warning). An explicitly requested mode that cannot be frozen is a :class:`ConfigError`.
    """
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
    fixed = replace_skill(cfg, observation="measured")
    check_skills_freezable(fixed)
    _check_min_visits(fixed)  # min_visits needs the commanded levels that "measured" lacks
    if warn is not None:
        warn(
            "dexgrip: the skills' default observation cannot be frozen into options yet; "
            "learning them on the measured levels (skill.observation = 'measured')"
        )
    return fixed


def replace_skill(cfg: PipelineConfig, **overrides: object) -> PipelineConfig:
    """``cfg`` with more ``[skill]`` overrides for every skill."""
    return replace(cfg, skill=SkillOverrides({**cfg.skill, **overrides}))
