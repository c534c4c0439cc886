"""Configuration of the main job (:mod:`dexgrip.training.pipeline`): one tree of frozen dataclasses.

:class:`PipelineConfig` is the tree and the only place of every default: its own fields are
the ``[run]`` table; ``orient`` is :class:`~dexgrip.training.hierarchical.OrientTrainingConfig`
(``[orient]``, its seed follows ``run.seed``); ``skill`` and ``per_skill`` are
:class:`SkillOverrides` of :class:`~dexgrip.training.skill_config.SkillTrainingConfig` fields
(``[skill]`` for every skill, ``[skill.NAME]`` for one; unset keys keep each skill's tuned
default); ``option`` is :class:`OptionOverrides` (``[option]``; unset keys keep the Option /
hand-coded defaults); ``randomize`` is :class:`RandomizeSettings` (``[randomize]``). The
``--quick`` preset is :data:`QUICK_CONFIG`. ``docs/cli.md`` lists every key with its default
(:func:`dexgrip.training.config_reference.key_table`, checked by a test).

Layers, later ones win: the defaults, the ``--quick`` preset, the ``--config`` file, flags
(``--set orient.alpha=0.3`` for any key). Every problem is a :class:`ConfigError` of one line
that names the key and the fix.
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import tomli_w

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from dexgrip.backends.randomization import PhysicsRanges
from dexgrip.backends.sensors import SENSOR_PROFILES
from dexgrip.constants import ORIENT_REWARDS, ORIENT_STARTS, SKILLS
from dexgrip.hierarchy.options import (
    Option,
    SettingsOnlyPolicy,
    hand_coded_option,
    learned_defaults,
    option_overrides,
)
from dexgrip.training.hierarchical import OrientTrainingConfig
from dexgrip.training.skill_config import (
    SKILL_OBJECTIVE_KEYS,
    SkillTrainingConfig,
    default_config,
)

__all__ = [
    "QUICK",
    "QUICK_CONFIG",
    "RUN_KEYS",
    "TABLES",
    "ConfigError",
    "OptionOverrides",
    "PipelineConfig",
    "RandomizeSettings",
    "SkillOverrides",
    "dump_toml",
    "load_toml",
    "merge",
    "parse_set",
    "resolve",
]

SKILL_MODES = ("learned", "hand-coded")
#: The tables of a config file, in the order they are written.
TABLES = ("run", "orient", "skill", "option", "randomize")


class ConfigError(ValueError):
    """A config file or flag is wrong (unknown key, bad value, unreadable file)."""


def _check_type(key: str, value: Any, want: Any) -> None:
    """Refuse a value of another kind than the example ``want`` before a dataclass uses it."""
    if isinstance(want, bool):
        ok = isinstance(value, bool)
    elif isinstance(want, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(want, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif isinstance(want, str):
        ok = isinstance(value, str)
    else:
        ok = True
    if not ok:
        raise ConfigError(
            f"{key} = {value!r}: expected a {type(want).__name__} like {want!r}; fix the value"
        )


def _unknown_keys(table: Mapping[str, Any], known: list[str], where: str, source: str) -> None:
    for k in table:
        if k not in known:
            raise ConfigError(f"{source}: unknown key '{where}.{k}'; known: {', '.join(known)}")


# --- the sections of overrides ----------------------------------------------------------------
class _Overrides(Mapping[str, Any]):
    """A section of overrides reads as the mapping of the keys it sets (:meth:`_entries`);
    two sections are equal when they set the same keys to the same values."""

    def _entries(self) -> Mapping[str, Any]:
        raise NotImplementedError

    def __getitem__(self, key: str) -> Any:
        return self._entries()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries())

    def __len__(self) -> int:
        return len(self._entries())

    def __repr__(self) -> str:
        return f"{type(self).__name__}({dict(self)!r})"

    def __eq__(self, other: object) -> bool:
        return Mapping.__eq__(self, other)

    __hash__ = None  # type: ignore[assignment]


#: The example value (and so the type) of each ``[option]`` key, from :class:`Option`.
OPTION_TYPES: dict[str, Any] = {
    **{f.name: f.default for f in fields(Option) if f.name not in ("skill", "policy")},
    "twist_initiation": "top",
}


@dataclass(frozen=True, eq=False, repr=False)
class OptionOverrides(_Overrides):
    """``[option]``: the termination of every option; None = unset (the option's default).

    Attributes:
        max_steps: most low-level actions of one option run.
        min_steps: fewest low-level actions before the option may stop.
        until_state_change: stop at a high-level state change.
        quantum: the option stops only after a whole number of these actions (but see
            stop_on_top and stop_beside_top).
        stop_at_home: stop when the fingers are back at the grasp levels.
        home_at_end: step the fingers back to the grasp levels before handing over.
        stop_on_top: stop as soon as the target reaches the top, mid-cycle too.
        stop_beside_top: a tilt stops mid-cycle too at a state change that leaves the
            target, this many degrees up, in a quadrant of the other tilt axis (90: never).
        twist_initiation: the initiation set of the z twists (top, held or any; lift and
            the tilts keep theirs).
    """

    max_steps: int | None = None
    min_steps: int | None = None
    until_state_change: bool | None = None
    quantum: int | None = None
    stop_at_home: bool | None = None
    home_at_end: bool | None = None
    stop_on_top: bool | None = None
    stop_beside_top: float | None = None
    twist_initiation: str | None = None

    def __post_init__(self) -> None:
        for k, v in self.items():
            _check_type(f"option.{k}", v, OPTION_TYPES[k])

    def _entries(self) -> dict[str, Any]:
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return {k: v for k, v in values.items() if v is not None}

    @classmethod
    def from_table(cls, table: Mapping[str, Any], source: str) -> OptionOverrides:
        """The ``[option]`` table, its keys checked."""
        if "initiation" in table:
            raise ConfigError(
                f"{source}: 'option.initiation' was replaced by 'option.twist_initiation' (the "
                "initiation set of the z twists: top, held or any; lift and the tilts keep theirs)"
            )
        _unknown_keys(table, [f.name for f in fields(cls)], "option", source)
        return cls(**table)


def skill_keys() -> list[str]:
    """The keys of ``[skill]`` and ``[skill.NAME]``: :class:`SkillTrainingConfig` fields."""
    return [f.name for f in fields(SkillTrainingConfig) if f.name != "seed"]


@dataclass(frozen=True, eq=False, repr=False)
class SkillOverrides(_Overrides):
    """``[skill]`` or ``[skill.NAME]``: :class:`SkillTrainingConfig` fields that replace the
    skill's tuned default (:func:`~dexgrip.training.skill_config.default_config`);
    ``set_values`` holds only the keys that are set. ``max_actions = 0`` (TOML has no null)
    means episodes only."""

    set_values: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "set_values", copy.deepcopy(dict(self.set_values)))
        known = skill_keys()
        for k in self.set_values:
            if k not in known:
                raise ConfigError(f"unknown key 'skill.{k}'; known: {', '.join(known)}")

    def _entries(self) -> Mapping[str, Any]:
        return self.set_values


def _skill_tables(
    table: Mapping[str, Any], source: str
) -> tuple[SkillOverrides, dict[str, SkillOverrides]]:
    """``[skill]`` -> the overrides for every skill and those of each ``[skill.NAME]``."""
    known = skill_keys()
    common: dict[str, Any] = {}
    per: dict[str, SkillOverrides] = {}
    for k, v in table.items():
        if k == "time_budget_s" or (isinstance(v, Mapping) and "time_budget_s" in v):
            raise ConfigError(
                f"{source}: 'skill.time_budget_s' was replaced by 'skill.max_actions' (skill "
                "budgets count environment actions, so a run does not depend on the machine)"
            )
        if k in SKILLS:
            if not isinstance(v, Mapping):
                raise ConfigError(f"{source}: skill.{k} must be a table ([skill.{k}])")
            _unknown_keys(v, known, f"skill.{k}", source)
            per[k] = SkillOverrides(v)
        elif k in known:
            common[k] = v
        else:
            raise ConfigError(
                f"{source}: unknown key 'skill.{k}'; use a SkillTrainingConfig field "
                f"({', '.join(known)}) or a skill name ({', '.join(SKILLS)})"
            )
    return SkillOverrides(common), per


@dataclass(frozen=True)
class RandomizeSettings:
    """``[randomize]``: grippers that are not the model, for the second evaluation and for
    qualification.

    Attributes:
        evaluate: evaluate the greedy policy on randomised grippers too.
        qualify: judge each learned option on randomised grippers too (with these sensors
            and ranges): it is kept only where it is worse than its gait on no measure there
            either.
        sensors: sensor profile of that evaluation and of those trials
            (``dexgrip.backends.sensors``).
        episodes: starts of that evaluation (at most ``orient.eval_episodes``).
        ranges: any :class:`~dexgrip.backends.PhysicsRanges` field overrides its range
            (written flat in the table: ``ball_mass = [0.08, 0.13]``).
    """

    evaluate: bool = True
    qualify: bool = True
    sensors: str = "realistic"
    episodes: int = 1000
    ranges: Mapping[str, Any] = field(default_factory=dict)

    #: the table's own keys; every other key of ``[randomize]`` is a range
    OWN_KEYS = ("evaluate", "qualify", "sensors", "episodes")

    def __post_init__(self) -> None:
        object.__setattr__(self, "ranges", copy.deepcopy(dict(self.ranges)))
        for k in self.OWN_KEYS:
            _check_type(f"randomize.{k}", getattr(self, k), getattr(RandomizeSettings, k))
        if self.episodes < 0:
            raise ConfigError(f"randomize.episodes = {self.episodes}: must be >= 0")
        if self.sensors not in SENSOR_PROFILES:
            raise ConfigError(
                f"randomize.sensors = {self.sensors!r}: choose one of {tuple(SENSOR_PROFILES)}"
            )
        PhysicsRanges.from_dict(self.ranges)  # its own errors (ValueError, TypeError)

    @classmethod
    def from_table(cls, table: Mapping[str, Any], source: str) -> RandomizeSettings:
        """The flat ``[randomize]`` table: its own keys, the rest ranges."""
        own = {k: v for k, v in table.items() if k in cls.OWN_KEYS}
        ranges = {k: v for k, v in table.items() if k not in cls.OWN_KEYS}
        try:
            return cls(**own, ranges=ranges)
        except ConfigError:
            raise
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: [randomize] {exc}; fix the value") from exc

    def table(self) -> dict[str, Any]:
        """The flat ``[randomize]`` table of these settings."""
        return {k: getattr(self, k) for k in self.OWN_KEYS} | copy.deepcopy(dict(self.ranges))

    def physics_ranges(self) -> PhysicsRanges:
        return PhysicsRanges.from_dict(self.ranges)


# --- the tree ---------------------------------------------------------------------------------
#: The least value of each ``[run]`` number (numpy's generators take no negative seeds).
RUN_MINIMUMS = {
    "seed": 0,
    "workers": 1,
    "checkpoint_every": 1,
    "skill_eval_episodes": 1,
    "qualify_episodes": 0,
    "qualify_confirm_episodes": 0,
    "min_visits": 0,
}


def _coerce(value: Any, cls: type) -> Any:
    """A plain mapping given for a section becomes that section's dataclass."""
    if isinstance(value, cls):
        return value
    if cls is RandomizeSettings:
        return RandomizeSettings.from_table(value, "randomize")
    if cls is SkillOverrides:
        return SkillOverrides(value)
    if cls is OptionOverrides:
        return OptionOverrides.from_table(value, "option")
    return cls(**value)


@dataclass(frozen=True)
class PipelineConfig:
    """The config of one run; its own fields are the ``[run]`` table.

    Attributes:
        seed: orient agent + env; skill i (paper order, from 0) gets seed + i.
        skills: ``"learned"``, ``"hand-coded"``, or the path of an options folder.
        workers: processes that train skills, and run qualification's and the evaluations'
            tasks, in parallel (the results do not depend on it).
        checkpoint_every: high-level training episodes between checkpoints (the evaluation
            checkpoints after each chunk of tasks).
        skill_eval_episodes: greedy evaluation episodes per learned skill.
        qualify_episodes: high-level trials per learned skill against its gait (0 = keep all).
        qualify_confirm_episodes: trials that confirm a skill not worse in the first ones
            (0 = one stage).
        min_visits: 0: learned options act greedily on their values; N >= 1: each follows its
            gait unless its data holds the gait's action at least N times in that state, and
            then takes the best action taken that often (safe policy improvement).
    """

    seed: int = 0
    skills: str = "learned"
    workers: int = 2
    checkpoint_every: int = 5
    skill_eval_episodes: int = 20
    qualify_episodes: int = 120
    qualify_confirm_episodes: int = 500
    min_visits: int = 0
    orient: OrientTrainingConfig = field(default_factory=OrientTrainingConfig)
    skill: SkillOverrides = field(default_factory=SkillOverrides)
    per_skill: Mapping[str, SkillOverrides] = field(default_factory=dict)
    option: OptionOverrides = field(default_factory=OptionOverrides)
    randomize: RandomizeSettings = field(default_factory=RandomizeSettings)

    def __post_init__(self) -> None:
        """Check the ``[run]`` values and the orient start and reward; turn plain mappings
        into their sections; ``orient.seed`` follows ``seed`` (so ``PipelineConfig(seed=3)``
        and ``replace(cfg, seed=3)`` seed the high level with 3, as :func:`resolve` does)."""
        for k in RUN_KEYS:
            _check_type(f"run.{k}", getattr(self, k), getattr(PipelineConfig, k))
        if self.skills not in SKILL_MODES and not Path(self.skills).is_dir():
            raise ConfigError(
                f"run.skills = {self.skills!r}: use 'learned', 'hand-coded' or an options folder "
                "(that exists)"
            )
        for k, low in RUN_MINIMUMS.items():
            if getattr(self, k) < low:
                raise ConfigError(f"run.{k} = {getattr(self, k)}: must be >= {low}")
        for k, allowed in (("start", ORIENT_STARTS), ("reward", ORIENT_REWARDS)):
            if getattr(self.orient, k) not in allowed:
                raise ConfigError(
                    f"orient.{k} = {getattr(self.orient, k)!r}: choose one of {allowed}"
                )
        set_ = object.__setattr__
        set_(self, "skill", _coerce(self.skill, SkillOverrides))
        set_(self, "per_skill", {s: _coerce(v, SkillOverrides) for s, v in self.per_skill.items()})
        set_(self, "option", _coerce(self.option, OptionOverrides))
        set_(self, "randomize", _coerce(self.randomize, RandomizeSettings))
        if self.orient.seed != self.seed:
            set_(self, "orient", replace(self.orient, seed=self.seed))

    @property
    def randomized_evaluation(self) -> bool:
        return self.randomize.evaluate

    @property
    def randomized_episodes(self) -> int:
        """Starts of the randomised evaluation: ``randomize.episodes``, at most as many as the
        nominal evaluation's."""
        return min(self.randomize.episodes, self.orient.eval_episodes)

    @property
    def evaluation_sensors(self) -> str:
        return self.randomize.sensors

    def physics_ranges(self) -> PhysicsRanges:
        """The :class:`~dexgrip.backends.PhysicsRanges` of the randomised evaluation."""
        return self.randomize.physics_ranges()

    def randomized_world(self) -> dict[str, Any]:
        """``dexgrip/Orient-v0`` keywords of a gripper drawn per task with the ``[randomize]``
        sensors: the randomised evaluation's and qualification's."""
        return {"sensors": self.evaluation_sensors, "randomize": self.physics_ranges()}

    def skill_config(self, skill: str) -> SkillTrainingConfig:
        """The :class:`SkillTrainingConfig` of ``skill``: the tuned defaults of its objective +
        overrides + seed."""
        given = {**self.skill, **self.per_skill.get(skill, {})}
        objective = {"objective": given["objective"]} if "objective" in given else {}
        if objective.get("objective") == "task":
            ignored = [k for k in SKILL_OBJECTIVE_KEYS if k in given]
            if ignored:
                raise ValueError(
                    f"skill {skill} learns in the task (objective = 'task'), which does not "
                    f"train with {', '.join(ignored)}; set them in the [skill.SKILL] tables of "
                    "the skills that learn the skill objective"
                )
        data = default_config(skill, **objective).to_dict()
        data.update(given)
        if data.get("max_actions") in (0, False):
            data["max_actions"] = None  # TOML has no null: 0 or false = episodes only
        data["seed"] = self.seed + SKILLS.index(skill)
        return SkillTrainingConfig.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """Everything, resolved (each skill's full training config included), JSON-ready."""
        out: dict[str, Any] = {
            "run": {k: getattr(self, k) for k in RUN_KEYS},
            "orient": asdict(self.orient),
            "skill": copy.deepcopy(dict(self.skill)),
            "per_skill": {k: copy.deepcopy(dict(v)) for k, v in self.per_skill.items()},
            "option": dict(self.option),
            "randomize": {**self.randomize.table(), "ranges": self.physics_ranges().to_dict()},
        }
        if self.skills == "learned":
            out["resolved_skills"] = {s: self.skill_config(s).to_dict() for s in SKILLS}
        if self.skills in SKILL_MODES:  # an options folder brings its own (its manifest)
            out["resolved_options"] = self.resolved_options()
        return out

    def learned_option_kwargs(self, skill: str, observation: str | None = None) -> dict[str, Any]:
        """The :class:`~dexgrip.hierarchy.Option` keywords of ``skill``'s learned option:
        ``learned_defaults(skill)`` and ``min_visits``, then the observation mode
        (``observation``, default the skill's own), then ``[option]`` (``twist_initiation`` for
        the z twists only)."""
        mode = observation or str(self.skill_config(skill).observation)
        kwargs: dict[str, Any] = {} if mode == "measured" else {"observation": mode}
        if self.min_visits:
            kwargs["min_visits"] = self.min_visits
        defaults = learned_defaults(skill)
        return {**kwargs, **option_overrides(skill, {**defaults, **self.option})}

    def resolved_options(self) -> dict[str, dict[str, Any]]:
        """Per skill, the settings of its hand-coded option (with its gait) where the run uses
        the gaits (``skills = "hand-coded"``, or qualification's fallbacks), and of its learned
        option for learned skills, as this config builds them (``Option.settings``)."""
        gaits = self.skills == "hand-coded" or self.qualify_episodes > 0
        out: dict[str, dict[str, Any]] = {}
        for s in SKILLS:
            out[s] = {"hand_coded": hand_coded_option(s, **self.option).settings()} if gaits else {}
            if self.skills == "learned":  # (the skill's own mode is checked when a run starts)
                kwargs = self.learned_option_kwargs(s, observation="measured")
                mode = str(self.skill_config(s).observation)
                settings = Option(s, SettingsOnlyPolicy(), **kwargs).settings()
                out[s]["learned"] = {**settings, "observation": mode}
        return out

    def layer(self) -> dict[str, Any]:
        """The config as a TOML-ready layer that :func:`resolve` turns back into this config."""
        orient = asdict(self.orient)
        orient.pop("seed")
        skill: dict[str, Any] = dict(self.skill)
        for name, over in self.per_skill.items():
            skill[name] = dict(over)
        return {
            "run": {k: getattr(self, k) for k in RUN_KEYS},
            "orient": orient,
            "skill": copy.deepcopy(skill),
            "option": dict(self.option),
            "randomize": self.randomize.table(),
        }


#: The ``[run]`` keys: the fields of :class:`PipelineConfig` that are not tables.
RUN_KEYS: tuple[str, ...] = tuple(
    f.name for f in fields(PipelineConfig) if f.name not in (*TABLES, "per_skill")
)


def _is_schedule(v: Mapping[str, Any]) -> bool:
    """A table that is one value (a schedule: ``{type = ...}``), not a table of keys."""
    return "kind" in v or "type" in v


def _changed(layer: Mapping[str, Any], base: Mapping[str, Any]) -> dict[str, Any]:
    """The keys of ``layer`` whose value differs from ``base``'s (tables compared per key)."""
    out: dict[str, Any] = {}
    for k, v in layer.items():
        if isinstance(v, Mapping) and isinstance(base.get(k), Mapping) and not _is_schedule(v):
            sub = _changed(v, base[k])
            if sub:
                out[k] = sub
        elif k not in base or base[k] != v:
            out[k] = copy.deepcopy(v)
    return out


#: The ``--quick`` preset: a few minutes on two cores.
QUICK_CONFIG = PipelineConfig(
    skill_eval_episodes=10,
    qualify_episodes=20,
    qualify_confirm_episodes=0,
    orient=OrientTrainingConfig(eval_episodes=30),
    skill=SkillOverrides({"max_actions": 6000}),
    randomize=RandomizeSettings(episodes=20),
)
#: ``--quick`` as a layer: the keys where :data:`QUICK_CONFIG` differs from the defaults.
QUICK: dict[str, Any] = _changed(QUICK_CONFIG.layer(), PipelineConfig().layer())


# --- layers ----------------------------------------------------------------------------------
def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file (no checks beyond syntax; :func:`resolve` checks keys)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {p} not found; give the path of a TOML file")
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {p} is not valid TOML ({exc}); fix the syntax") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config file {p} cannot be read ({exc})") from exc


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge of two layers (``over`` wins; tables merge, other values replace)."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) and not _is_schedule(v):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """``["orient.alpha=0.3", "skill.lift.episodes=10"]`` -> a layer (values parsed as TOML)."""
    layer: dict[str, Any] = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key or "." not in key:
            raise ConfigError(f"--set {item!r}: use TABLE.KEY=VALUE, e.g. --set orient.alpha=0.3")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare word is a string: --set run.skills=hand-coded
        parts = key.split(".")
        node = layer
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {item!r}: {p} is both a table and a value")
        node[parts[-1]] = value
    return layer


def _orient_table(table: Mapping[str, Any], source: str) -> OrientTrainingConfig:
    keys = [f.name for f in fields(OrientTrainingConfig) if f.name != "seed"]
    _unknown_keys(table, keys, "orient", source)
    defaults = asdict(OrientTrainingConfig())
    for k, v in table.items():
        _check_type(f"orient.{k}", v, defaults[k])
    try:
        return OrientTrainingConfig(**table)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: [orient] {exc}; fix the value") from exc


def resolve(layer: Mapping[str, Any], *, source: str = "config") -> PipelineConfig:
    """Check a merged layer and build the :class:`PipelineConfig`; :class:`ConfigError` if bad."""
    for k, v in layer.items():
        if k not in TABLES:
            raise ConfigError(f"{source}: unknown key {k!r}; top-level tables are {sorted(TABLES)}")
        if not isinstance(v, Mapping):
            raise ConfigError(f"{source}: {k} must be a table ([{k}]), got {v!r}")
    run = dict(layer.get("run", {}))
    for k in run:
        if k not in RUN_KEYS:
            raise ConfigError(
                f"{source}: unknown key 'run.{k}'; known: {', '.join(sorted(RUN_KEYS))}"
            )
    orient = _orient_table(layer.get("orient", {}), source)
    skill, per_skill = _skill_tables(layer.get("skill", {}), source)
    option = OptionOverrides.from_table(layer.get("option", {}), source)
    randomize = RandomizeSettings.from_table(layer.get("randomize", {}), source)
    cfg = PipelineConfig(
        **run, orient=orient, skill=skill, per_skill=per_skill, option=option, randomize=randomize
    )
    for s in SKILLS:
        try:
            cfg.skill_config(s)
        except (TypeError, ValueError) as exc:
            where = f"[skill.{s}] or [skill]" if s in per_skill else "[skill]"
            raise ConfigError(f"{source}: {where}: {exc}; fix the value") from exc
    return cfg


# --- writing ---------------------------------------------------------------------------------
def _without_none(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _without_none(v) for k, v in value.items() if v is not None}
    return value


def dump_toml(layer: Mapping[str, Any], header: str = "") -> str:
    """A layer as TOML text (``tomli_w``; ``None`` left out, as TOML has no null), with
    ``header`` as comment lines on top."""
    comments = "".join(f"# {h}\n" for h in header.splitlines())
    return comments + tomli_w.dumps(_without_none(layer))
