"""Options: frozen low-level skills used as the high-level agent's actions.

An :class:`Option` pairs a frozen policy (a saved skill agent or a hand-coded gait) with a
termination rule. An option ends, whichever comes first:

- when the ball is dropped or lost (always);
- after ``max_steps`` actions of its policy;
- when the high-level state changes (``until_state_change``), but not before ``min_steps``
  and only after a whole number of ``quantum`` actions (a hand-coded gait stops at the end of
  a cycle, where its fingers are back at the levels it started from), except:
- with ``stop_on_top`` (and ``until_state_change``), when the target reaches the top (a
  change into an on-top state), not before ``min_steps`` but mid-cycle too: a tilt gait's
  cycle turns the ball further than the top band is wide, so at the end of a cycle the
  target is often past the top again (the hand-coded tilts stop so, and then step home;
  ``docs/skills.md``);
- with ``stop_beside_top`` (a tilt, with ``until_state_change``), at a state change that
  leaves the target, at least that many degrees up, in a quadrant that the tilts about the
  other axis turn up; not before ``min_steps`` and half a ``quantum``, but mid-cycle too.
  The target is then passing beside the top instead of over it. Finishing the cycle would
  carry it down the far side, where the same axis's other tilt turns it back along the same
  path (the hand-coded tilts stop so);
- when the task's goal is reached.

Those counts are the policy's own actions: the pauses the task makes while the ball settles
at the goal (``OrientEnv``'s ``settle_steps``) and the homing steps below are low-level
steps of the option too, but they are not the policy's.

With ``home_at_end`` an option that ends (but for a drop or the goal) with the ball held and
its commanded levels off the grasp levels first steps them back
(:func:`~dexgrip.hierarchy.homing.homing_action`), so the next option starts where skills
start; learned options do this by default (:func:`learned_defaults`; not ``lower``), and the
tilt gaits, which may stop mid-cycle on top or beside it; the other gaits end their closed
cycles at the grasp levels anyway.

Each option also has an *initiation set* (Sutton, Precup & Singh 1999): ``lift`` can start
only while the ball is down, the z twists (``rotate_right``, ``rotate_left``) only while it is
held with the target on top (``"top"``: they correct the heading), the tilts and ``lower``
whenever it is held. Chosen outside its initiation set an option declines: the gripper pauses
for one control period (one low-level step) and the high-level agent pays for a wasted action.

Why the twists wait for the target to be on top: started in a quadrant state a twist turns
the target into the next quadrant within a cycle or two, which the 33-state high level cannot
tell from progress; a learned high level then settled on twists in quadrant states and, where
a twist and a tilt lead into each other's states, looped between them until the episode's
limit. With ``"top"`` each quadrant state has 5 options to try instead of 7
(``docs/log/2026-12-13-design-measurements.md``). ``twist_initiation="held"`` (``[option]
twist_initiation``) lets the twists start in any held state.

With ``min_visits`` a learned option takes its gait's action wherever the agent's data holds
that action fewer than ``min_visits`` times in the state, and otherwise the best action the
data holds that often, leaving the gait at most once from each commanded posture in a run
(safe policy improvement, :mod:`dexgrip.hierarchy.conservative`; ``improvement`` holds its
per-run state).

High-level learning never changes an option: options only call ``act(obs, greedy=True)``, which
never learns, and an :class:`OptionSet` loaded from a folder checks each agent file against
the SHA-256 recorded in its manifest.
"""

from __future__ import annotations

import hashlib
import numbers
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from gymnasium import spaces

from dexgrip._atomic import atomic_write_json, read_format_json
from dexgrip._version import __version__
from dexgrip.agents import AgentFileError, load_agent
from dexgrip.agents.base import BaseAgent
from dexgrip.constants import CONTROL_PERIOD_S, N_ACTORS, SKILLS
from dexgrip.envs.actions import N_ACTIONS
from dexgrip.envs.levels import N_LEVELS
from dexgrip.envs.observations import (
    COMMANDED_VIEWS,
    LABELLED_VIEWS,
    OPTION_VIEWS,
    agent_observation,
    agent_observation_space,
)
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.hierarchy.conservative import SafeImprovement
from dexgrip.hierarchy.observation import HighLevelState

MANIFEST = "manifest.json"
INITIATION_SETS = ("down", "held", "top", "any")
#: The z twists, whose default initiation set is ``"top"`` (target on top, ball held).
TWIST_SKILLS = ("rotate_right", "rotate_left")
#: The initiation sets ``twist_initiation`` may give the twists.
TWIST_INITIATION_SETS = ("top", "held", "any")
#: The most low-level steps an option may take (``max_steps``): 200 s of the gripper at its
#: 0.2 s control period, where the whole task takes about 60 (the paper).
MAX_OPTION_STEPS = 1000
_INT_SETTINGS = ("max_steps", "min_steps", "quantum", "min_visits")
_BOOL_SETTINGS = ("until_state_change", "stop_at_home", "home_at_end", "stop_on_top")
#: The x/y tilts, whose gaits stop mid-cycle on top or beside it (``stop_on_top``,
#: ``stop_beside_top``) and then step home; ``SKILLS[q]`` turns quadrant ``q`` up
#: (``hierarchy.observation``).
TILT_SKILLS = ("rotate_x_pos", "rotate_y_pos", "rotate_x_neg", "rotate_y_neg")
#: ``stop_beside_top`` of the hand-coded tilts, deg of target elevation. A tilt's cycle turns
#: the ball about 40 deg; from 70 deg up, a target whose path misses the top band is read in a
#: quadrant of the other axis on its way past (``docs/skills.md``).
BESIDE_TOP_ELEVATION = 70.0
#: Settings a manifest saved before they existed lacks, and the value that means "off".
OFF_IN_OLD_MANIFESTS: dict[str, Any] = {
    "home_at_end": False,
    "stop_on_top": False,
    "stop_beside_top": 90.0,
    "min_visits": 0,
}
MANIFEST_FORMAT = "dexgrip.optionset"
MANIFEST_VERSION = 1
#: The version of a manifest with a ``min_visits`` option: a dexgrip that reads only version 1
#: would run such an option greedily, so it refuses the folder instead.
SAFE_MANIFEST_VERSION = 2

#: The spaces every skill agent must have been trained on (SkillEnv, discrete observations).
SKILL_OBSERVATION_SPACE = spaces.MultiDiscrete([N_LEVELS] * N_ACTORS)
#: ... or, for ``observation="both"``, measured then commanded levels.
SKILL_BOTH_OBSERVATION_SPACE = agent_observation_space(SKILL_OBSERVATION_SPACE, "both")
#: ... or, for ``observation="sensed"``, those and the ball's sensors, binned.
SKILL_SENSED_OBSERVATION_SPACE = agent_observation_space(SKILL_OBSERVATION_SPACE, "sensed")
SKILL_ACTION_SPACE = spaces.Discrete(N_ACTIONS)
#: Observation mode -> the space a skill agent of that mode observes.
SKILL_OBSERVATION_SPACES = {
    "measured": SKILL_OBSERVATION_SPACE,
    "commanded": SKILL_OBSERVATION_SPACE,
    "both": SKILL_BOTH_OBSERVATION_SPACE,
    "sensed": SKILL_SENSED_OBSERVATION_SPACE,
}


def skill_observation_mode(space: Any) -> str | None:
    """The observation mode of a skill agent observing ``space`` (None: not a skill's); 12
    levels are ``"measured"``, though a ``"commanded"`` agent has that space too
    (:func:`agent_view`)."""
    return next((m for m, s in SKILL_OBSERVATION_SPACES.items() if s == space), None)


def agent_view(agent: Any, recorded: str | None = None) -> str | None:
    """The view a skill agent was trained on: its ``labels["observation"]`` (set for the views
    whose space is another's, :data:`~dexgrip.envs.observations.LABELLED_VIEWS`), else
    ``recorded`` (the skill's record, for an agent saved before the label) where its space is
    the agent's, else the one its observation space shows (:func:`skill_observation_mode`)."""
    label = getattr(agent, "labels", {}).get("observation")
    if label in LABELLED_VIEWS:
        return str(label)
    space = getattr(agent, "observation_space", None)
    if recorded is not None and SKILL_OBSERVATION_SPACES.get(recorded) == space:
        return recorded
    return skill_observation_mode(space)


class OptionSetError(ValueError):
    """An options folder or manifest is missing, incomplete, mismatched or corrupt."""


class Policy(Protocol):
    """What an option needs from a frozen low-level policy."""

    def act(self, obs: Any, greedy: bool = False) -> int: ...


class SettingsOnlyPolicy:
    """Stands in for a policy where only an option's settings are built and checked."""

    def act(self, obs: Any, greedy: bool = False) -> int:
        raise RuntimeError("SettingsOnlyPolicy cannot act; give the option a real policy")


@dataclass(frozen=True)
class Option:
    """A frozen skill policy plus its termination rule.

    Attributes:
        skill: the skill name (one of ``dexgrip.SKILLS``); also picks the action mapping.
        policy: the frozen low-level policy (an agent or :class:`HandCodedSkill`).
        max_steps: actions of the policy after which the option ends (settling pauses and
            ``home_at_end``'s steps back to the grasp levels come on top).
        min_steps: actions of the policy before a high-level state change may end it.
        until_state_change: end when the high-level state changes.
        quantum: the option may only end on a state change after a multiple of this many of
            its policy's actions (but see ``stop_on_top`` and ``stop_beside_top``);
            if the ball drops mid-cycle the gait still finishes its cycle (in the air), so the
            fingers are back at their cycle's levels for the next option.
        initiation: where the option can start: ``"down"`` (ball on the seat), ``"held"``,
            ``"top"`` (held with the target on top) or ``"any"``; default ``"down"`` for
            ``lift``, ``"top"`` for the z twists, ``"held"`` for the others.
        stop_at_home: a state change ends the option only when the commanded levels are back
            at the grasp levels (the learned counterpart of ``quantum``: the next option then
            starts where skills were trained to start).
        home_at_end: when the option ends with the ball held but its commanded levels away
            from the grasp levels (``max_steps`` ran out, or ``stop_at_home`` is off), it steps
            them back first (:func:`~dexgrip.hierarchy.homing.homing_action`, one level per
            actor and step; the steps count as the option's), so the next option starts at the
            grasp levels, or as close to them as this skill's moves get (both fingers of a pair
            move at once, so an offset another skill's lateral convention made may stay).
        stop_on_top: a state change that brings the target on top ends the option at once,
            not before ``min_steps`` but whatever ``quantum`` and ``stop_at_home`` say (with
            ``home_at_end`` it then steps home; without, it hands over mid-cycle).
        stop_beside_top: target elevation, deg, from which a state change that leaves the
            target in a quadrant that the tilts about the other axis turn up ends a tilt at
            once, as ``stop_on_top`` does, but not in its first half ``quantum`` (90: never;
            other skills ignore it). The first actions of a tilt regrip and wobble the ball
            by a few degrees: a target near a quadrant's diagonal crosses it on them, and a
            stop there would hand the same state back.
        observation: what the policy sees: ``"measured"`` (12 measured levels, the paper's
            state), ``"commanded"`` (the 12 commanded levels alone), ``"both"`` (measured
            then commanded levels, 24 values) or ``"sensed"`` (those and the ball's IR lift
            and IMU rate, binned, 26 values). An agent labelled with the view it was trained
            on (``labels["observation"]``) must be given that view.
        min_visits: 0: a learned policy takes its greedy action. N >= 1: safe improvement over
            the skill's gait (:mod:`dexgrip.hierarchy.conservative`): the gait's action unless
            the agent took it at least N times in that state while learning, else the
            best-valued action among those taken that often, leaving the gait at most once
            from each commanded posture in a run. Needs a tabular agent that counted its
            visits and ``observation="both"`` or ``"sensed"``.
        source: ``"agent"`` (a saved agent) or ``"hand_coded"``.
    """

    skill: str
    policy: Policy = field(compare=False)
    max_steps: int = 40
    min_steps: int = 1
    until_state_change: bool = True
    quantum: int = 1
    initiation: str = ""
    stop_at_home: bool = False
    home_at_end: bool = False
    stop_on_top: bool = False
    stop_beside_top: float = 90.0
    observation: str = "measured"
    min_visits: int = 0
    source: str = "agent"
    improvement: SafeImprovement | None = field(default=None, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.skill not in SKILLS:
            raise ValueError(f"unknown skill {self.skill!r}; choose one of {SKILLS}")
        for name in _INT_SETTINGS:
            value = getattr(self, name)
            if not isinstance(value, numbers.Integral) or isinstance(value, bool | np.bool_):
                raise TypeError(
                    f"option {self.skill}: {name}={value!r} must be a whole number of steps"
                )
            object.__setattr__(self, name, int(value))
        for name in _BOOL_SETTINGS:
            value = getattr(self, name)
            if not isinstance(value, bool | np.bool_):
                raise TypeError(f"option {self.skill}: {name}={value!r} must be true or false")
            object.__setattr__(self, name, bool(value))
        beside = self.stop_beside_top
        if not isinstance(beside, numbers.Real) or isinstance(beside, bool | np.bool_):
            raise TypeError(
                f"option {self.skill}: stop_beside_top={beside!r} must be an elevation in degrees"
            )
        if not 0.0 <= beside <= 90.0:
            raise ValueError(
                f"option {self.skill}: stop_beside_top={beside!r} must be in [0, 90] degrees "
                "(90: never)"
            )
        object.__setattr__(self, "stop_beside_top", float(beside))
        if self.max_steps > MAX_OPTION_STEPS:
            raise ValueError(
                f"option {self.skill}: max_steps={self.max_steps} is more than "
                f"{MAX_OPTION_STEPS} actions "
                f"({MAX_OPTION_STEPS * CONTROL_PERIOD_S:.0f} s of the gripper at least); "
                "use a smaller max_steps"
            )
        trained_for = getattr(self.policy, "labels", {}).get("skill")
        if isinstance(self.policy, BaseAgent) and trained_for not in (None, self.skill):
            raise ValueError(
                f"option {self.skill}: its agent was trained for skill {trained_for!r}; give "
                f"the agent of {self.skill}"
            )
        if not self.initiation:
            object.__setattr__(self, "initiation", default_initiation(self.skill))
        if self.observation not in OPTION_VIEWS:
            raise ValueError(
                f"option {self.skill}: observation={self.observation!r} is not one of "
                f"{OPTION_VIEWS}"
            )
        trained_on = getattr(self.policy, "labels", {}).get("observation")
        if isinstance(self.policy, BaseAgent) and trained_on not in (None, self.observation):
            raise ValueError(
                f"option {self.skill}: its agent was trained on observation {trained_on!r}, "
                f"not {self.observation!r}; pass observation={trained_on!r}"
            )
        space = self.policy.observation_space if isinstance(self.policy, BaseAgent) else None
        if space is not None and space != SKILL_OBSERVATION_SPACES[self.observation]:
            fits = skill_observation_mode(space)
            hint = f"pass observation={fits!r}" if fits else "use a skill agent"
            raise ValueError(
                f"option {self.skill}: its agent observes {space}, but observation="
                f"{self.observation!r} feeds it {SKILL_OBSERVATION_SPACES[self.observation]}; "
                f"{hint}"
            )
        if self.min_visits:
            self._check_min_visits()
            object.__setattr__(self, "improvement", SafeImprovement(self.skill, self.min_visits))
        if self.initiation not in INITIATION_SETS:
            raise ValueError(
                f"option {self.skill}: initiation={self.initiation!r} is not one of "
                f"{INITIATION_SETS}"
            )
        if not (1 <= self.min_steps <= self.max_steps and 1 <= self.quantum <= self.max_steps):
            raise ValueError(
                f"option {self.skill}: need 1 <= min_steps <= max_steps and "
                f"1 <= quantum <= max_steps, got min_steps={self.min_steps}, "
                f"max_steps={self.max_steps}, quantum={self.quantum}"
            )

    def _check_min_visits(self) -> None:
        """Refuse ``min_visits`` where there is no learned policy with counts to weigh."""
        where = f"option {self.skill}: min_visits={self.min_visits}"
        if self.min_visits < 0:
            raise ValueError(f"{where} must be >= 0 (0: the greedy policy)")
        if self.source != "agent":
            raise ValueError(f"{where} weighs a learned agent against its gait; a gait has none")
        if isinstance(self.policy, SettingsOnlyPolicy):
            return
        if self.observation not in COMMANDED_VIEWS:
            raise ValueError(
                f"{where} needs the commanded levels to follow the gait; use observation='both' "
                "or 'sensed'"
            )
        table = getattr(self.policy, "visit_table", None)
        if table is None or table.n_rows == 0:
            raise ValueError(
                f"{where}: its policy holds no visit counts (not a tabular agent, one saved "
                "before dexgrip counted them, or one never trained); train the skill again or "
                "set min_visits=0"
            )

    def settings(self) -> dict[str, Any]:
        """Every field but the policy, JSON-ready; a hand-coded option adds its ``gait``
        (prefix and cycle of finger-pair actions)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "policy" and f.init}
        if self.source == "hand_coded" and isinstance(self.policy, HandCodedSkill):
            out["gait"] = _gait_record(self.policy)
        return out

    def may_stop(
        self, steps: int, *, at_home: bool = True, to_top: bool = False, beside_top: bool = False
    ) -> bool:
        """Whether a high-level state change may end the option after ``steps`` steps
        (``at_home``: the commanded levels are the grasp levels; ``to_top``: the change
        brought the target on top; ``beside_top``: :meth:`passes_beside_top` of the new
        state)."""
        if not (self.until_state_change and steps >= self.min_steps):
            return False
        if to_top and self.stop_on_top:
            return True
        if beside_top and steps >= self.quantum // 2:  # not on the option's first wobbles
            return True
        return steps % self.quantum == 0 and (at_home or not self.stop_at_home)

    def passes_beside_top(self, state: HighLevelState) -> bool:
        """Whether this option is a tilt and ``state`` has the target at least
        ``stop_beside_top`` deg up in a quadrant that the tilts about the other axis turn up."""
        if self.skill not in TILT_SKILLS or state.quadrant is None:
            return False
        own = SKILLS.index(self.skill)  # the quadrant this tilt turns up
        other_axis = (state.quadrant - own) % 2 == 1
        return other_axis and state.elevation >= self.stop_beside_top

    def policy_observation(self, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """What the frozen policy is fed from a step's ``obs`` and ``info``: measured levels,
        commanded levels, measured + commanded, or those and the ball's sensors, binned
        (``"sensed"``)."""
        return agent_observation(obs, info, self.observation)

    def can_start(self, held: bool, on_top: bool = False) -> bool:
        """Whether the option may start with the ball held (True) or down (False), the target
        on top or not."""
        if self.initiation == "any":
            return True
        if self.initiation == "down":
            return not held
        return held and (on_top or self.initiation == "held")

    def begin(self) -> None:
        """Reset the policy's per-run state (the step counter of a hand-coded gait; with
        ``min_visits``, the gait's phase and the states left the gait from)."""
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()
        if self.improvement is not None:
            self.improvement.reset()

    def act(self, obs: Any) -> int:
        """The policy's action for ``obs`` (:meth:`policy_observation`)."""
        if self.improvement is None:
            return int(self.policy.act(obs, greedy=True))
        agent: Any = self.policy
        return self.improvement.choose(np.asarray(obs), agent.q_values(obs), agent.visits(obs))


#: Option settings recorded in the manifest (and read back): every field but these three.
_TERMINATION_KEYS = tuple(
    f.name for f in fields(Option) if f.init and f.name not in ("skill", "policy", "source")
)


#: Settings of an option around a learned skill unless told otherwise
#: (``dexgrip.training.freezing.learned_option``): it hands over at a high-level state change
#: and steps its fingers back to the grasp levels first. Waiting for the policy to come back
#: to them by itself (``stop_at_home``) can leave a learned lift pausing off them until
#: ``max_steps``, and the gaits after it then fail
#: (``docs/log/2026-12-13-design-measurements.md``).
LEARNED_DEFAULTS: dict[str, Any] = {"home_at_end": True}
#: ... except ``lower``, whose job is to leave the grasp: a state change on the way down (high
#: to medium) must not end it and grip again, so it keeps waiting for the grasp levels.
LEARNED_LOWER_DEFAULTS: dict[str, Any] = {"stop_at_home": True}


def learned_defaults(skill: str) -> dict[str, Any]:
    """The option settings a learned ``skill`` gets unless told otherwise."""
    return dict(LEARNED_LOWER_DEFAULTS if skill == "lower" else LEARNED_DEFAULTS)


def default_initiation(skill: str) -> str:
    """The initiation set an option of ``skill`` gets unless told otherwise."""
    if skill == "lift":
        return "down"
    return "top" if skill in TWIST_SKILLS else "held"


def option_overrides(skill: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """``overrides`` as one skill's :class:`Option` fields: ``twist_initiation`` becomes the
    ``initiation`` of the z twists and is dropped for the other skills."""
    kwargs = dict(overrides)
    twist = kwargs.pop("twist_initiation", None)
    if twist is not None and twist not in TWIST_INITIATION_SETS:
        raise ValueError(f"twist_initiation={twist!r} is not one of {TWIST_INITIATION_SETS}")
    if twist is not None and skill in TWIST_SKILLS:
        kwargs["initiation"] = twist
    return kwargs


def hand_coded_option(skill: str, **overrides: Any) -> Option:
    """An option around the hand-coded gait of ``skill``.

    Defaults: a gait with a prefix (``lift``, ``lower``: their cycle is a one-step pause; a
    tilt's start cycle) finishes the prefix (``min_steps``); a cyclic gait stops only at the end
    of a cycle (``quantum`` = cycle length; a prefix must be a whole number of cycles long), so
    the fingers are back at the grasp levels between options, but a tilt stops as soon as the
    target reaches the top, or passes beside it (``BESIDE_TOP_ELEVATION``), and then steps
    home (``stop_on_top``, ``stop_beside_top``, ``home_at_end``; the homing also brings back
    to the grasp levels a tilt started off them by the option before);
    ``max_steps`` is the largest multiple of the cycle not above 40 (at least the prefix).
    ``overrides``: :class:`Option` fields, or ``twist_initiation`` (:func:`option_overrides`).
    """
    overrides = option_overrides(skill, overrides)
    policy = HandCodedSkill(skill)
    cycle = len(policy.script.cycle)
    prefix = len(policy.script.prefix)
    if prefix % cycle and "quantum" not in overrides:
        raise ValueError(
            f"the {skill} gait's prefix ({prefix} actions) is not a whole number of its "
            f"{cycle}-action cycles; the option could not stop at the end of a cycle "
            "(pass quantum= to choose its stops)"
        )
    kwargs: dict[str, Any] = {
        "min_steps": max(prefix, 1),
        "quantum": cycle,
        "max_steps": max(prefix, 40 // cycle * cycle),
        "stop_on_top": skill in TILT_SKILLS,
        "stop_beside_top": BESIDE_TOP_ELEVATION if skill in TILT_SKILLS else 90.0,
        "home_at_end": skill in TILT_SKILLS,
    }
    kwargs.update(overrides)
    return Option(skill, policy, source="hand_coded", **kwargs)


class OptionSet(Sequence[Option]):
    """The eight options in the paper's order of high-level actions."""

    def __init__(self, options: Sequence[Option]) -> None:
        names = tuple(o.skill for o in options)
        if names != SKILLS:
            raise OptionSetError(
                f"an OptionSet needs one option per skill in order {SKILLS}, got {names}"
            )
        self._options = tuple(options)
        self.files: dict[str, Path] = {}  # skill -> agent file, for options loaded from disk

    @classmethod
    def hand_coded(cls, **overrides: Any) -> OptionSet:
        """All eight hand-coded gaits (the paper's "hand-coded initial policies")."""
        return cls([hand_coded_option(s, **overrides) for s in SKILLS])

    def with_termination(self, **overrides: Any) -> OptionSet:
        """The same policies with other termination settings (for all options;
        ``twist_initiation`` for the z twists, :func:`option_overrides`)."""
        new = OptionSet([replace(o, **option_overrides(o.skill, overrides)) for o in self._options])
        new.files = dict(self.files)
        return new

    def __getitem__(self, index: int) -> Option:  # type: ignore[override]
        return self._options[index]

    def __len__(self) -> int:
        return len(self._options)

    def __iter__(self) -> Iterator[Option]:
        return iter(self._options)

    # --- files ----------------------------------------------------------------------------
    def save(self, folder: str | os.PathLike[str]) -> Path:
        """Write every agent option as ``<skill>.npz`` plus ``manifest.json`` into ``folder``.

        Agent files that already live in ``folder`` (a set loaded from it) are not rewritten,
        so their bytes stay identical.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        entries = []
        for option in self._options:
            entry = option.settings()  # a gait's record included
            if option.source == "agent":
                target = folder / f"{option.skill}.npz"
                existing = self.files.get(option.skill)
                if existing is None or existing.resolve() != target.resolve():
                    option.policy.save(target)  # type: ignore[attr-defined]
                entry["file"] = target.name
                entry["sha256"] = _sha256(target)
            entries.append(entry)
        manifest = {
            "format": MANIFEST_FORMAT,
            "format_version": (
                SAFE_MANIFEST_VERSION
                if any(o.min_visits for o in self._options)
                else MANIFEST_VERSION
            ),
            "dexgrip_version": __version__,
            "options": entries,
        }
        atomic_write_json(folder / MANIFEST, manifest)
        return folder

    @classmethod
    def load(cls, folder: str | os.PathLike[str]) -> OptionSet:
        """Load an options folder; clear errors name the file that is wrong."""
        folder = Path(folder)
        path = folder / MANIFEST
        if not path.is_file():
            raise OptionSetError(f"{path}: no options manifest; save an OptionSet there first")
        manifest = read_format_json(
            path,
            fmt=MANIFEST_FORMAT,
            version=(MANIFEST_VERSION, SAFE_MANIFEST_VERSION),
            what="manifest",
            error=OptionSetError,
        )
        entries = manifest.get("options")
        if not isinstance(entries, list):
            raise OptionSetError(f"{path}: manifest has no list of options")
        skills = tuple(e.get("skill") for e in entries if isinstance(e, dict))
        if skills != SKILLS:
            missing = [s for s in SKILLS if s not in skills]
            raise OptionSetError(
                f"{path}: manifest lists skills {skills}; need {SKILLS} in order"
                + (f" (missing {missing})" if missing else "")
            )
        options, files = [], {}
        for entry in entries:
            skill = entry["skill"]
            term = {k: entry[k] for k in _TERMINATION_KEYS if k in entry}
            for key, off in OFF_IN_OLD_MANIFESTS.items():
                term.setdefault(key, off)  # saved before the key existed: off, as it ran
            source = entry.get("source", "agent")
            if source not in ("agent", "hand_coded"):
                raise OptionSetError(
                    f"{path}: option {skill!r} has source {source!r}; use 'agent' or 'hand_coded'"
                )
            if source == "hand_coded":
                option = _option_from_manifest(path, skill, None, term)
                _check_gait(path, option, entry.get("gait"))
                options.append(option)
                continue
            file = folder / str(entry.get("file", f"{skill}.npz"))
            if file.name != f"{skill}.npz":
                raise OptionSetError(
                    f"{path}: option {skill!r} points at agent file {file.name!r}; OptionSet.save "
                    f"names it {skill}.npz (were two entries swapped?); freeze the options again"
                )
            if not file.is_file():
                raise OptionSetError(f"{file}: agent file of skill {skill!r} is missing")
            if not isinstance(entry.get("sha256"), str):
                raise OptionSetError(
                    f"{path}: option {skill!r} has no SHA-256 of its agent file; save the "
                    "OptionSet again (OptionSet.save records it)"
                )
            if _sha256(file) != entry["sha256"]:
                raise OptionSetError(
                    f"{file}: does not match the manifest (SHA-256 differs); the skill file was "
                    "changed or replaced"
                )
            obs_space = SKILL_OBSERVATION_SPACES.get(
                str(term.get("observation")), SKILL_OBSERVATION_SPACE
            )
            try:
                agent = load_agent(
                    file, observation_space=obs_space, action_space=SKILL_ACTION_SPACE
                )
            except AgentFileError as exc:
                raise OptionSetError(f"{file}: cannot be used as skill {skill!r}: {exc}") from exc
            trained_for = agent.labels.get("skill")
            if trained_for is not None and trained_for != skill:
                raise OptionSetError(
                    f"{file}: holds the agent of skill {trained_for!r}, but {path} lists it as "
                    f"skill {skill!r}; freeze the options again from the run's skills"
                )
            options.append(_option_from_manifest(path, skill, agent, term))
            files[skill] = file
        result = cls(options)
        result.files = files
        return result


def _option_from_manifest(path: Path, skill: str, agent: Any, term: dict[str, Any]) -> Option:
    """An option from manifest settings; bad values become an error naming the manifest."""
    try:
        if agent is None:
            return hand_coded_option(skill, **term)
        return Option(skill, agent, source="agent", **term)
    except (TypeError, ValueError) as exc:
        raise OptionSetError(f"{path}: option {skill!r} has bad settings {term}: {exc}") from exc


def _gait_record(policy: Any) -> dict[str, list[list[int]]]:
    """A hand-coded gait as JSON: its prefix and cycle of finger-pair actions."""
    script = policy.script
    return {"prefix": [list(p) for p in script.prefix], "cycle": [list(p) for p in script.cycle]}


def _check_gait(path: Path, option: Option, recorded: Any) -> None:
    """Refuse a hand-coded option saved with another gait than today's ``SCRIPTS`` (a folder
    from another dexgrip version): its stops were chosen for that gait's cycle."""
    today = _gait_record(option.policy)
    cycle = len(today["cycle"])
    fix = "freeze the options again (dexgrip run --skills hand-coded, or OptionSet.hand_coded())"
    if recorded is None:  # saved before gaits were recorded: its stops must fit today's cycle
        if option.quantum % cycle:
            raise OptionSetError(
                f"{path}: hand-coded option {option.skill!r} stops every {option.quantum} "
                f"steps, not at the end of today's {cycle}-action gait cycle (the folder was made "
                f"with another gait); {fix}"
            )
        return
    if recorded != today:
        raise OptionSetError(
            f"{path}: hand-coded option {option.skill!r} was saved with the gait cycle "
            f"{recorded.get('cycle') if isinstance(recorded, dict) else recorded}, today's is "
            f"{today['cycle']}; {fix}"
        )


def as_option_set(options: OptionSet | str | os.PathLike[str] | None) -> OptionSet:
    """An OptionSet from a set, a folder, or None (= the hand-coded gaits)."""
    if options is None:
        return OptionSet.hand_coded()
    if isinstance(options, OptionSet):
        return options
    if isinstance(options, (str, os.PathLike)):
        return OptionSet.load(options)
    raise TypeError(f"options must be an OptionSet, a folder path or None, not {type(options)}")


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()
