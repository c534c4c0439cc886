"""The config tree checks itself: a bad value is one line naming the key and the fix."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from dexgrip.training.config import (
    QUICK,
    QUICK_CONFIG,
    ConfigError,
    OptionOverrides,
    PipelineConfig,
    RandomizeSettings,
    SkillOverrides,
    dump_toml,
    resolve,
    tomllib,
)


@pytest.mark.parametrize(
    ("build", "needle"),
    [
        (lambda: PipelineConfig(workers=0), "run.workers = 0: must be >= 1"),
        (lambda: PipelineConfig(seed="x"), "run.seed = 'x'"),
        (lambda: PipelineConfig(skills="learnt"), "run.skills = 'learnt'"),
        (lambda: replace(PipelineConfig(), qualify_episodes=-1), "run.qualify_episodes"),
        (lambda: PipelineConfig(min_visits=-2), "run.min_visits = -2: must be >= 0"),
        (lambda: PipelineConfig(min_visits=2.5), "run.min_visits = 2.5"),
        (lambda: OptionOverrides(max_steps="many"), "option.max_steps = 'many'"),
        (lambda: OptionOverrides(stop_beside_top=True), "option.stop_beside_top = True"),
        (lambda: SkillOverrides({"alpah": 0.1}), "unknown key 'skill.alpah'"),
        (lambda: RandomizeSettings(episodes=-1), "randomize.episodes = -1: must be >= 0"),
        (lambda: RandomizeSettings(sensors="noisy"), "randomize.sensors = 'noisy'"),
    ],
)
def test_a_bad_value_names_its_key(build, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.").replace("(", r"\(")) as exc:
        build()
    assert "\n" not in str(exc.value)


def test_sections_read_as_the_keys_that_are_set() -> None:
    option = OptionOverrides(max_steps=24)
    assert option == {"max_steps": 24} and dict(option) == {"max_steps": 24}
    assert not OptionOverrides() and "max_steps" in option and "quantum" not in option
    cfg = PipelineConfig(skill={"episodes": 3}, option={"quantum": 2})  # plain mappings too
    assert isinstance(cfg.skill, SkillOverrides) and cfg.skill == {"episodes": 3}
    assert isinstance(cfg.option, OptionOverrides) and cfg.option == {"quantum": 2}


def test_an_option_key_reaches_the_gaits_it_applies_to() -> None:
    resolved = resolve({"option": {"stop_beside_top": 60}}).to_dict()["resolved_options"]
    assert resolved["rotate_y_pos"]["hand_coded"]["stop_beside_top"] == 60.0  # a TOML int
    assert resolved["rotate_y_pos"]["learned"]["stop_beside_top"] == 60.0
    assert (
        resolve({}).to_dict()["resolved_options"]["rotate_y_pos"]["hand_coded"]["stop_beside_top"]
        == 70.0
    )


def test_min_visits_reaches_the_learned_options_only() -> None:
    resolved = resolve({"run": {"min_visits": 12}}).to_dict()["resolved_options"]
    for skill in ("rotate_x_pos", "rotate_right", "lift"):
        assert resolved[skill]["learned"]["min_visits"] == 12
        assert resolved[skill]["hand_coded"]["min_visits"] == 0
    greedy = resolve({}).to_dict()["resolved_options"]["rotate_x_pos"]["learned"]
    assert greedy["min_visits"] == 0


def test_the_task_objective_brings_its_own_tuned_defaults() -> None:
    cfg = resolve({"skill": {"rotate_x_pos": {"objective": "task", "alpha": 0.3}}})
    task = cfg.skill_config("rotate_x_pos")
    assert (task.objective, task.gamma, task.q_init, task.alpha) == ("task", 1.0, -100.0, 0.3)
    assert task.seed == 1  # the run's seed plus the skill's index, as for every skill
    other = cfg.skill_config("rotate_x_neg")
    assert (other.objective, other.gamma, other.q_init) == ("skill", 0.95, 0.0)


def test_lower_cannot_take_the_task_objective() -> None:
    with pytest.raises(ConfigError, match=r"\[skill\]: skill lower cannot learn in the task"):
        resolve({"skill": {"objective": "task"}})
    cfg = resolve({"skill": {"objective": "task", "lower": {"objective": "skill"}}})
    assert [cfg.skill_config(s).objective for s in ("lift", "lower")] == ["task", "skill"]
    with pytest.raises(ConfigError, match="objective must be one of"):
        resolve({"skill": {"objective": "episode"}})
    with pytest.raises(ConfigError, match="set demo_dataset to None"):
        resolve({"skill": {"rotate_x_pos": {"objective": "task", "demo_dataset": "gaits"}}})
    with pytest.raises(ConfigError, match="does not train with max_steps, grasp_bonus;"):
        resolve({"skill": {"grasp_bonus": 2.0, "max_steps": 30, "lift": {"objective": "task"}}})
    with pytest.raises(ConfigError, match="not observation='commanded'; set observation='both'"):
        resolve({"skill": {"lift": {"objective": "task", "observation": "commanded"}}})


def test_the_in_task_example_config_resolves() -> None:
    from pathlib import Path

    from dexgrip.constants import SKILLS
    from dexgrip.training.config import load_toml

    path = Path(__file__).resolve().parents[2] / "examples" / "in_task.toml"
    cfg = resolve(load_toml(path), source=str(path))
    objectives = {s: cfg.skill_config(s).objective for s in SKILLS}
    assert objectives == {s: "skill" if s == "lower" else "task" for s in SKILLS}
    assert cfg.min_visits == 3


def test_the_from_scratch_example_config_sets_each_skill_and_a_run_can_freeze_it() -> None:
    from pathlib import Path

    from dexgrip.constants import SKILLS
    from dexgrip.training.config import load_toml
    from dexgrip.training.pipeline import check_skills_freezable

    path = Path(__file__).resolve().parents[2] / "examples" / "from_scratch.toml"
    cfg = resolve(load_toml(path), source=str(path))
    views = {s: cfg.skill_config(s).observation for s in SKILLS}
    q_init = {s: cfg.skill_config(s).q_init for s in SKILLS}
    assert views == {s: "both" if s == "lower" else "commanded" for s in SKILLS}
    assert q_init == {s: 0.0 if s in ("lift", "lower") else 30.0 for s in SKILLS}
    assert {cfg.skill_config(s).demo_episodes for s in SKILLS} == {0}
    check_skills_freezable(cfg)  # the commanded view is an option's view too
    kwargs = cfg.learned_option_kwargs("rotate_right")
    assert kwargs["observation"] == "commanded"


def test_the_quick_preset_is_a_config_and_its_layer_the_changed_keys() -> None:
    assert resolve(QUICK) == QUICK_CONFIG
    assert QUICK["orient"] == {"eval_episodes": 30}
    assert QUICK["skill"] == {"max_actions": 6000}


def test_the_written_toml_reads_back_with_ranges_and_schedules() -> None:
    cfg = resolve(
        {
            "skill": {"epsilon": {"type": "Constant", "value": 0.1}, "lift": {"episodes": 2}},
            "option": {"max_steps": 24},
            "randomize": {"ball_mass": [0.08, 0.13], "sensors": "ideal"},
        }
    )
    text = dump_toml(cfg.layer(), "a\nheader")
    assert text.startswith("# a\n# header\n")
    assert resolve(tomllib.loads(text)) == cfg


def test_a_skill_trained_on_the_commanded_levels_is_saved_with_its_view(tmp_path: Path) -> None:
    """Its space is the measured levels': the label is what tells an option its view."""
    from dexgrip.agents import load_agent
    from dexgrip.hierarchy import Option
    from dexgrip.training.skill_config import default_config
    from dexgrip.training.skill_trainer import train_skill

    views = {}
    for view in ("commanded", "measured"):
        cfg = default_config(
            "lift", observation=view, demo_episodes=0, episodes=1, max_actions=None
        )
        res = train_skill("lift", cfg)
        views[view] = load_agent(res.agent.save(tmp_path / f"{view}.npz")).labels
    assert views == {"commanded": {"skill": "lift", "observation": "commanded"},
                     "measured": {"skill": "lift"}}  # fmt: skip
    agent = load_agent(tmp_path / "commanded.npz")
    with pytest.raises(ValueError, match="pass observation='commanded'"):
        Option("lift", agent)
