"""Configuration of the main job (:mod:`dexgrip.training.pipeline`) from TOML files and flags.

A config file has three tables; every key is optional (defaults below)::

    [run]
    seed = 0                  # orient agent + env; skill i (paper order, from 0) gets seed + i
    skills = "learned"        # "learned", "hand-coded", or the path of an options folder
    workers = 2               # processes that train skills in parallel
    checkpoint_every = 5      # high-level episodes between checkpoints
    skill_eval_episodes = 20  # greedy evaluation episodes per learned skill
    qualify_episodes = 120    # high-level trials per learned skill against its gait (0 = keep all)
    qualify_confirm_episodes = 500  # trials that confirm a skill not worse in the first ones

    [orient]                  # dexgrip.training.hierarchical.OrientTrainingConfig (not seed)
    episodes = 60
    eval_episodes = 1000

    [skill]                   # dexgrip.training.skill_config.SkillTrainingConfig, for every skill
    max_actions = 20000       # online training actions per skill; 0 = episodes only
    [skill.rotate_right]      # ... and for one skill
    episodes = 2000

    [option]                  # termination of every option (dexgrip.hierarchy.Option fields)
    max_steps = 40            # unset keys keep the Option / hand-coded defaults

    [randomize]               # the second evaluation, on grippers that are not the model
    evaluate = true           # evaluate the greedy policy on randomised grippers too
    sensors = "realistic"     # sensor profile of that evaluation (dexgrip.backends.sensors)
    episodes = 1000           # starts of that evaluation (at most orient.eval_episodes)
    ball_mass = [0.08, 0.13]  # any dexgrip.backends.PhysicsRanges field overrides its range

Layers, later ones win: the defaults, the ``--quick`` preset, the ``--config`` file, flags
(``--set orient.alpha=0.3`` for any key). Every problem is a :class:`ConfigError` of one line
that names the key and the fix.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from dexgrip.constants import SKILLS
from dexgrip.training.hierarchical import OrientTrainingConfig

__all__ = [
    "QUICK",
    "RUN_DEFAULTS",
    "ConfigError",
    "PipelineConfig",
    "dump_toml",
    "load_toml",
    "merge",
    "parse_set",
    "resolve",
]

SKILL_MODES = ("learned", "hand-coded")

#: ``[run]`` keys and their defaults.
RUN_DEFAULTS: dict[str, Any] = {
    "seed": 0,
    "skills": "learned",
    "workers": 2,
    "checkpoint_every": 5,
    "skill_eval_episodes": 20,
    "qualify_episodes": 120,
    "qualify_confirm_episodes": 500,
}

#: The ``--quick`` preset: a few minutes on two cores.
QUICK: dict[str, Any] = {
    "run": {"skill_eval_episodes": 10, "qualify_episodes": 20, "qualify_confirm_episodes": 0},
    "orient": {"episodes": 60, "eval_episodes": 30},
    "skill": {"max_actions": 6000},
    "randomize": {"episodes": 20},
}


#: ``[randomize]`` keys other than the :class:`~dexgrip.backends.PhysicsRanges` fields.
RANDOMIZE_DEFAULTS: dict[str, Any] = {"evaluate": True, "sensors": "realistic", "episodes": 1000}


#: ``[option]`` keys: termination of every option (``dexgrip.hierarchy.Option`` fields) and
#: ``twist_initiation``, the initiation set of the z twists (``"top"``, ``"held"`` or
#: ``"any"``). Unset keys keep the Option / hand-coded defaults. Example values show the types.
OPTION_KEYS: dict[str, Any] = {
    "max_steps": 40,
    "min_steps": 1,
    "until_state_change": True,
    "quantum": 1,
    "stop_at_home": False,
    "home_at_end": True,
    "twist_initiation": "top",
}


class ConfigError(ValueError):
    """A config file or flag is wrong (unknown key, bad value, unreadable file)."""


def _orient_keys() -> list[str]:
    return [f.name for f in fields(OrientTrainingConfig) if f.name != "seed"]


def _skill_keys() -> list[str]:
    from dexgrip.training.skill_config import SkillTrainingConfig

    return [f.name for f in fields(SkillTrainingConfig) if f.name != "seed"]


@dataclass(frozen=True)
class PipelineConfig:
    """The resolved config of one run (see the module docstring for the keys)."""

    seed: int = 0
    skills: str = "learned"
    workers: int = 2
    checkpoint_every: int = 5
    skill_eval_episodes: int = 20
    qualify_episodes: int = 120
    qualify_confirm_episodes: int = 500
    orient: OrientTrainingConfig = field(default_factory=OrientTrainingConfig)
    skill: Mapping[str, Any] = field(default_factory=dict)
    per_skill: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    option: Mapping[str, Any] = field(default_factory=dict)
    #: ``[randomize]``: ``evaluate``, ``sensors`` and range overrides (PhysicsRanges fields)
    randomize: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """``orient.seed`` is not a key of its own: it follows ``seed``, as in :func:`resolve`
        (so ``PipelineConfig(seed=3)`` and ``replace(cfg, seed=3)`` seed the high level with 3)."""
        if self.orient.seed != self.seed:
            object.__setattr__(self, "orient", replace(self.orient, seed=self.seed))

    def _randomize_key(self, key: str) -> Any:
        return self.randomize.get(key, RANDOMIZE_DEFAULTS[key])

    @property
    def randomized_evaluation(self) -> bool:
        return bool(self._randomize_key("evaluate"))

    @property
    def randomized_episodes(self) -> int:
        """Starts of the randomised evaluation: ``randomize.episodes``, at most as many as the
        nominal evaluation's."""
        return min(int(self._randomize_key("episodes")), self.orient.eval_episodes)

    @property
    def evaluation_sensors(self) -> str:
        return str(self._randomize_key("sensors"))

    def physics_ranges(self) -> Any:
        """The :class:`~dexgrip.backends.PhysicsRanges` of the randomised evaluation."""
        from dexgrip.backends.randomization import PhysicsRanges

        overrides = {k: v for k, v in self.randomize.items() if k not in RANDOMIZE_DEFAULTS}
        return PhysicsRanges.from_dict(overrides)

    def skill_config(self, skill: str) -> Any:
        """The :class:`SkillTrainingConfig` of ``skill``: tuned default + overrides + seed."""
        from dexgrip.training.skill_config import SkillTrainingConfig, default_config

        kw = {**self.skill, **self.per_skill.get(skill, {})}
        data = default_config(skill).to_dict()
        data.update(kw)
        if data.get("max_actions") in (0, False):
            data["max_actions"] = None  # TOML has no null: 0 or false = episodes only
        data["seed"] = self.seed + SKILLS.index(skill)
        return SkillTrainingConfig.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """Everything, resolved (each skill's full training config included), JSON-ready."""
        out: dict[str, Any] = {
            "run": {k: getattr(self, k) for k in RUN_DEFAULTS},
            "orient": asdict(self.orient),
            "skill": copy.deepcopy(dict(self.skill)),
            "per_skill": {k: dict(v) for k, v in self.per_skill.items()},
            "option": dict(self.option),
            "randomize": {
                **RANDOMIZE_DEFAULTS,
                **self.randomize,
                "ranges": self.physics_ranges().to_dict(),
            },
        }
        if self.skills == "learned":
            out["resolved_skills"] = {s: self.skill_config(s).to_dict() for s in SKILLS}
        if self.skills in SKILL_MODES:  # an options folder brings its own (its manifest)
            out["resolved_options"] = self.resolved_options()
        return out

    def learned_option_kwargs(self, skill: str, observation: str | None = None) -> dict[str, Any]:
        """The :class:`~dexgrip.hierarchy.Option` keywords of ``skill``'s learned option:
        ``learned_defaults(skill)``, then the observation mode (``observation``, default the
        skill's own), then ``[option]`` (``twist_initiation`` for the z twists only)."""
        from dexgrip.hierarchy.options import learned_defaults, option_overrides

        mode = observation or str(self.skill_config(skill).observation)
        kwargs = {} if mode == "measured" else {"observation": mode}
        defaults = learned_defaults(skill)
        return {**kwargs, **option_overrides(skill, {**defaults, **self.option})}

    def resolved_options(self) -> dict[str, dict[str, Any]]:
        """Per skill, the settings of its hand-coded option (with its gait) where the run uses
        the gaits (``skills = "hand-coded"``, or qualification's fallbacks), and of its learned
        option for learned skills, as this config builds them (``Option.settings``)."""
        from dexgrip.hierarchy.options import Option, hand_coded_option

        gaits = self.skills == "hand-coded" or self.qualify_episodes > 0
        out: dict[str, dict[str, Any]] = {}
        for s in SKILLS:
            out[s] = {"hand_coded": hand_coded_option(s, **self.option).settings()} if gaits else {}
            if self.skills == "learned":  # (the skill's own mode is checked when a run starts)
                kwargs = self.learned_option_kwargs(s, observation="measured")
                mode = str(self.skill_config(s).observation)
                out[s]["learned"] = {**Option(s, None, **kwargs).settings(), "observation": mode}
        return out

    def layer(self) -> dict[str, Any]:
        """The config as a TOML-ready layer that :func:`resolve` turns back into this config."""
        orient = asdict(self.orient)
        orient.pop("seed")
        skill: dict[str, Any] = copy.deepcopy(dict(self.skill))
        for name, over in self.per_skill.items():
            skill[name] = dict(over)
        return {
            "run": {k: getattr(self, k) for k in RUN_DEFAULTS},
            "orient": orient,
            "skill": skill,
            "option": dict(self.option),
            "randomize": copy.deepcopy(dict(self.randomize)),
        }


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


def _is_schedule(v: Mapping[str, Any]) -> bool:
    return "kind" in v or "type" in v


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


def _check_type(key: str, value: Any, want: Any) -> None:
    """Refuse a value of the wrong kind before a dataclass sees it."""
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


def resolve(layer: Mapping[str, Any], *, source: str = "config") -> PipelineConfig:
    """Check a merged layer and build the :class:`PipelineConfig`; :class:`ConfigError` if bad."""
    tables = {"run", "orient", "skill", "option", "randomize"}
    for k, v in layer.items():
        if k not in tables:
            raise ConfigError(f"{source}: unknown key {k!r}; top-level tables are {sorted(tables)}")
        if not isinstance(v, Mapping):
            raise ConfigError(f"{source}: {k} must be a table ([{k}]), got {v!r}")
    run = dict(RUN_DEFAULTS)
    for k, v in layer.get("run", {}).items():
        if k not in RUN_DEFAULTS:
            raise ConfigError(
                f"{source}: unknown key 'run.{k}'; known: {', '.join(sorted(RUN_DEFAULTS))}"
            )
        _check_type(f"run.{k}", v, RUN_DEFAULTS[k])
        run[k] = v
    if run["skills"] not in SKILL_MODES and not Path(run["skills"]).is_dir():
        raise ConfigError(
            f"run.skills = {run['skills']!r}: use 'learned', 'hand-coded' or an options folder "
            "(that exists)"
        )
    for k, low in (
        ("seed", 0),  # numpy's generators take no negative seeds
        ("workers", 1),
        ("checkpoint_every", 1),
        ("skill_eval_episodes", 1),
        ("qualify_episodes", 0),
        ("qualify_confirm_episodes", 0),
    ):
        if run[k] < low:
            raise ConfigError(f"run.{k} = {run[k]}: must be >= {low}")
    okeys = _orient_keys()
    defaults = asdict(OrientTrainingConfig())
    orient_kw: dict[str, Any] = {}
    for k, v in layer.get("orient", {}).items():
        if k not in okeys:
            raise ConfigError(f"{source}: unknown key 'orient.{k}'; known: {', '.join(okeys)}")
        _check_type(f"orient.{k}", v, defaults[k])
        orient_kw[k] = v
    try:
        orient = OrientTrainingConfig(seed=run["seed"], **orient_kw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: [orient] {exc}; fix the value") from exc
    for k, v in (("start", orient.start), ("reward", orient.reward)):
        allowed = ("rest", "grasp", "mixed") if k == "start" else ("per_option", "per_step")
        if v not in allowed:
            raise ConfigError(f"orient.{k} = {v!r}: choose one of {allowed}")
    skeys = _skill_keys()
    common: dict[str, Any] = {}
    per: dict[str, dict[str, Any]] = {}
    for k, v in layer.get("skill", {}).items():
        if k == "time_budget_s" or (isinstance(v, Mapping) and "time_budget_s" in v):
            raise ConfigError(
                f"{source}: 'skill.time_budget_s' was replaced by 'skill.max_actions' (skill "
                "budgets count environment actions, so a run does not depend on the machine)"
            )
        if k in SKILLS:
            if not isinstance(v, Mapping):
                raise ConfigError(f"{source}: skill.{k} must be a table ([skill.{k}])")
            for kk in v:
                if kk not in skeys:
                    raise ConfigError(
                        f"{source}: unknown key 'skill.{k}.{kk}'; known: {', '.join(skeys)}"
                    )
            per[k] = dict(v)
        elif k in skeys:
            common[k] = v
        else:
            raise ConfigError(
                f"{source}: unknown key 'skill.{k}'; use a SkillTrainingConfig field "
                f"({', '.join(skeys)}) or a skill name ({', '.join(SKILLS)})"
            )
    option = dict(layer.get("option", {}))
    for k, v in option.items():
        if k == "initiation":
            raise ConfigError(
                f"{source}: 'option.initiation' was replaced by 'option.twist_initiation' (the "
                "initiation set of the z twists: top, held or any; lift and the tilts keep theirs)"
            )
        if k not in OPTION_KEYS:
            raise ConfigError(
                f"{source}: unknown key 'option.{k}'; known: {', '.join(OPTION_KEYS)}"
            )
        _check_type(f"option.{k}", v, OPTION_KEYS[k])
    randomize = _randomize_table(layer.get("randomize", {}), source)
    cfg = PipelineConfig(
        seed=run["seed"],
        skills=run["skills"],
        workers=run["workers"],
        checkpoint_every=run["checkpoint_every"],
        skill_eval_episodes=run["skill_eval_episodes"],
        qualify_episodes=run["qualify_episodes"],
        qualify_confirm_episodes=run["qualify_confirm_episodes"],
        orient=orient,
        skill=common,
        per_skill=per,
        option=option,
        randomize=randomize,
    )
    for s in SKILLS:
        try:
            cfg.skill_config(s)
        except (TypeError, ValueError) as exc:
            where = f"[skill.{s}] or [skill]" if s in per else "[skill]"
            raise ConfigError(f"{source}: {where}: {exc}; fix the value") from exc
    return cfg


def _randomize_table(table: Mapping[str, Any], source: str) -> dict[str, Any]:
    """Check ``[randomize]``: its own keys, then the ranges (through PhysicsRanges)."""
    from dexgrip.backends.randomization import PhysicsRanges
    from dexgrip.backends.sensors import SENSOR_PROFILES

    out = dict(table)
    for k, want in RANDOMIZE_DEFAULTS.items():
        if k in out:
            _check_type(f"randomize.{k}", out[k], want)
    if out.get("episodes", 0) < 0:
        raise ConfigError(f"randomize.episodes = {out['episodes']}: must be >= 0")
    if out.get("sensors", "realistic") not in SENSOR_PROFILES:
        raise ConfigError(
            f"randomize.sensors = {out['sensors']!r}: choose one of {tuple(SENSOR_PROFILES)}"
        )
    ranges = {k: v for k, v in out.items() if k not in RANDOMIZE_DEFAULTS}
    try:
        PhysicsRanges.from_dict(ranges)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: [randomize] {exc}; fix the value") from exc
    return out


def orient_only(cfg: PipelineConfig, **orient: Any) -> PipelineConfig:
    """``cfg`` with other orient settings."""
    return replace(cfg, orient=replace(cfg.orient, **orient))


# --- writing ---------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        items = ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items() if x is not None)
        return "{" + items + "}"
    raise TypeError(f"cannot write {v!r} to TOML")


def dump_toml(layer: Mapping[str, Any], header: str = "") -> str:
    """A layer as TOML text (tables of scalars, schedules as inline tables; ``None`` left out)."""
    lines = [f"# {h}" for h in header.splitlines()] if header else []

    def table(name: str, body: Mapping[str, Any]) -> None:
        scalars = {
            k: v
            for k, v in body.items()
            if v is not None and not (isinstance(v, Mapping) and not _is_schedule(v))
        }
        subs = {k: v for k, v in body.items() if isinstance(v, Mapping) and not _is_schedule(v)}
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        lines.append("")
        for k, v in subs.items():
            table(f"{name}.{k}", v)

    for name, body in layer.items():
        table(name, body)
    return "\n".join(lines) + "\n"
