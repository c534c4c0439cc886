"""Learned low-level skills: configs, varied starts, learning beats random, parallel training."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dexgrip.agents import ExponentialDecay, QLambda, TabularAgent, load_agent
from dexgrip.envs.observations import agent_observation
from dexgrip.envs.scripted import SCRIPTS, HandCodedSkill
from dexgrip.training.demonstrations import prefer_pause_on_ties
from dexgrip.training.skill_config import SkillTrainingConfig, default_config
from dexgrip.training.skill_eval import RandomPolicy, evaluate_chain, evaluate_skill
from dexgrip.training.skill_trainer import train_skill, train_skills
from dexgrip.training.skill_training_env import make_skill_env


# --- configuration ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("algorithm", "DQN", "unknown algorithm"),
        ("alpha", 1.5, "alpha"),
        ("epsilon", -0.1, "epsilon"),
        ("gamma", 1.01, "gamma"),
        ("lam", float("nan"), "lam"),
        ("chain_prob", 2.0, "chain_prob"),
        ("task_prob", -0.5, "task_prob"),
        ("task_options", -1, "task_options"),
        ("trace", "sticky", "trace"),
        ("episodes", -1, "episodes"),
        ("max_steps", 0, "max_steps"),
        ("max_steps", 101, "max_steps"),
        ("episodes", 2.5, "episodes"),
        ("drop_penalty", 1.0, "drop_penalty"),
        ("demo_alpha", 0.0, "demo_alpha"),
        ("max_actions", 0, "max_actions"),
        ("max_actions", 2.5, "max_actions"),
        ("max_actions", True, "max_actions"),
        ("seed", None, "seed"),
    ],
)
def test_config_rejects_bad_values(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SkillTrainingConfig(**{field: value})


def test_config_rejects_schedule_leaving_unit_interval() -> None:
    with pytest.raises(ValueError, match="epsilon"):
        SkillTrainingConfig(epsilon=ExponentialDecay(1.5, 0.99, 0.01))


def test_config_round_trips_through_json() -> None:
    cfg = default_config("rotate_right", episodes=7, seed=3)
    again = SkillTrainingConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again == cfg
    with pytest.raises(ValueError, match="unknown config keys"):
        SkillTrainingConfig.from_dict({**cfg.to_dict(), "alhpa": 0.1})


def test_default_config_for_every_skill_and_bad_names() -> None:
    import dexgrip

    for skill in dexgrip.SKILLS:
        assert isinstance(default_config(skill), SkillTrainingConfig)
    with pytest.raises(ValueError, match="unknown skill"):
        default_config("rotate_z")
    with pytest.raises(ValueError, match="unknown skill"):
        train_skill("spin")


# --- starts -----------------------------------------------------------------------------------
def test_varied_starts_are_seeded_and_chain_from_other_skills() -> None:
    env = make_skill_env("rotate_right", warmup_steps=3, chain_prob=0.6, chain_steps=6)
    starts, heights = [], []
    obs0, _ = env.reset(seed=4)
    for _ in range(8):
        _, info = env.reset()
        starts.append(info["start"])
        heights.append(info["height"])
    env.close()
    assert {"fresh"} < set(starts)  # both fresh and chained starts occur
    assert all(h >= 0.083 for h in heights)  # every start holds the ball
    env2 = make_skill_env("rotate_right", warmup_steps=3, chain_prob=0.6, chain_steps=6)
    obs1, _ = env2.reset(seed=4)
    env2.close()
    np.testing.assert_array_equal(obs0, obs1)


def test_task_starts_hand_over_a_held_ball_in_new_orientations() -> None:
    env = make_skill_env("rotate_x_neg", task_prob=1.0, task_options=2, observation="both")
    seen = []
    obs, info = env.reset(seed=5)
    for _ in range(6):
        assert info["start"] == "task"
        assert env.unwrapped.ball_held and 0.083 <= info["height"] <= env.unwrapped.max_height
        np.testing.assert_array_equal(obs[12:], info["levels"])  # the levels the options left
        seen.append(np.round(info["ball_euler"], 3))
        obs, info = env.reset()
    env.close()
    assert len({tuple(e) for e in seen}) == len(seen)  # every start a new orientation
    again = make_skill_env("rotate_x_neg", task_prob=1.0, task_options=2, observation="both")
    _, info1 = again.reset(seed=5)
    again.close()
    np.testing.assert_allclose(info1["ball_euler"], seen[0], atol=1e-3)
    with pytest.raises(ValueError, match="task_prob"):
        make_skill_env("rotate_x_neg", task_prob=1.5)
    with pytest.raises(ValueError, match="task_options"):
        make_skill_env("rotate_x_neg", task_prob=0.5, task_options=-1)


def test_progress_clip_bounds_the_rotation_term() -> None:
    env = make_skill_env("rotate_right", progress_clip=1.0, max_steps=16)
    obs, _ = env.reset(seed=0)
    gait = HandCodedSkill("rotate_right")
    clipped = 0
    for _ in range(16):
        obs, reward, term, _, info = env.step(gait.act(obs))
        terms = info["reward_terms"]
        assert -1.0 <= terms["progress"] <= 1.0
        assert reward == pytest.approx(sum(terms.values()))
        clipped += abs(info["angle_change"]) > 1.0
        if term:
            break
    env.close()
    assert clipped > 0  # the z gait turns more than 1 deg in some steps
    with pytest.raises(ValueError, match="progress_clip"):
        SkillTrainingConfig(progress_clip=0.0)


def test_grasp_bonus_pays_once_per_gait_cycle() -> None:
    env = make_skill_env("rotate_right", grasp_bonus=2.0, max_steps=20)
    obs, _ = env.reset(seed=0)
    gait = HandCodedSkill("rotate_right")
    paid = []
    for t in range(20):
        obs, reward, term, _, info = env.step(gait.act(obs))
        if "grasp_bonus" in info["reward_terms"]:
            paid.append(t + 1)
            assert reward == pytest.approx(sum(info["reward_terms"].values()))
        if term:
            break
    env.close()
    assert paid == [6, 12, 18]  # the 6-action z cycle returns to the grasp levels
    with pytest.raises(ValueError, match="grasp_bonus"):
        SkillTrainingConfig(grasp_bonus=-1.0)


@pytest.mark.parametrize(
    ("mode", "size"), [("measured", 12), ("commanded", 12), ("both", 24), ("sensed", 26)]
)
def test_observation_modes(mode: str, size: int) -> None:
    env = make_skill_env("rotate_left", observation=mode, max_steps=3)
    assert env.observation_space.shape == (size,)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    if mode != "measured":
        np.testing.assert_array_equal(obs[-12:] if size < 26 else obs[12:24], info["levels"])
    obs, *_, info = env.step(0)
    assert env.observation_space.contains(obs)
    env.close()
    with pytest.raises(ValueError, match="observation"):
        agent_observation(obs, info, "pixels")


def test_drop_penalty_is_a_named_reward_term() -> None:
    env = make_skill_env("rotate_right", drop_penalty=-5.0, max_steps=60)
    env.reset(seed=0)
    policy = RandomPolicy(0)
    for _ in range(60):
        _, reward, _, _, info = env.step(policy.act())
        if info["dropped"]:
            assert info["reward_terms"]["drop_penalty"] == -5.0
            assert reward == pytest.approx(sum(info["reward_terms"].values()))
            break
    else:
        pytest.fail("random actions did not drop the ball in 60 steps")
    env.close()


# --- learning ---------------------------------------------------------------------------------
def test_rotate_right_learned_beats_random(capsys: pytest.CaptureFixture[str]) -> None:
    """A small budget (~2k actions) already beats the random policy's reward per step clearly."""
    cfg = default_config(
        "rotate_right",
        episodes=60,
        max_steps=20,
        demo_episodes=10,
        chain_prob=0.0,
        continue_prob=0.0,
        warmup_steps=0,
        max_actions=None,
        seed=1,
    )
    res = train_skill("rotate_right", cfg)
    assert len(res.episodes) == 60 and res.env_steps > 0
    kw = {"seed": 11, "warmup_steps": 0, "chain_prob": 0.0, "max_steps": 20}
    learned = evaluate_skill("rotate_right", res.agent, 6, observation=cfg.observation, **kw)
    rand = evaluate_skill("rotate_right", RandomPolicy(2), 6, **kw)
    hand = evaluate_skill("rotate_right", HandCodedSkill("rotate_right"), 6, **kw)
    with capsys.disabled():
        print(
            f"\nrotate_right reward/step: learned {learned.reward_per_step:.2f}, random "
            f"{rand.reward_per_step:.2f}, hand-coded {hand.reward_per_step:.2f}; deg/action "
            f"{learned.progress_per_action:.2f} / {rand.progress_per_action:.2f} / "
            f"{hand.progress_per_action:.2f}; drops {learned.drop_rate:.2f} / "
            f"{rand.drop_rate:.2f} / {hand.drop_rate:.2f} ({res.wall_seconds:.1f} s training)"
        )
    assert learned.reward_per_step > rand.reward_per_step + 1.0
    assert learned.progress_per_action > 1.5  # degrees about -z per action
    assert learned.drop_rate <= 0.5 < rand.drop_rate


def test_pause_tiebreak_only_touches_untried_pause_entries() -> None:
    env = make_skill_env("rotate_left", max_steps=3)
    agent = QLambda(env.observation_space, env.action_space, alpha=0.5, gamma=0.9, epsilon=0.0)
    obs, _ = env.reset(seed=0)
    s = agent.indexer(obs)
    row = agent.table.row(s)
    agent.table.add_one(row, 3, -1.0)  # everything tried was bad
    assert agent.act(obs, greedy=True) != 3
    assert prefer_pause_on_ties(agent) == 1
    assert agent.act(obs, greedy=True) == 48  # (7, 7) pause wins the tie
    assert prefer_pause_on_ties(agent) == 0  # idempotent
    env.close()


def test_evaluate_skill_metrics_are_consistent() -> None:
    m = evaluate_skill(
        "rotate_left",
        HandCodedSkill("rotate_left"),
        3,
        seed=0,
        warmup_steps=0,
        chain_prob=0.0,
        max_steps=15,
    )
    assert m.episodes == 3 and m.unit == "deg"
    assert 0.0 <= m.drop_rate <= 1.0 and 0.0 <= m.success_rate <= 1.0
    assert m.mean_length <= 15
    assert m.progress_per_action > 2.0  # the gait from a fresh grasp
    with pytest.raises(ValueError, match="episodes"):
        evaluate_skill("rotate_left", RandomPolicy(0), 0, seed=0)


def test_train_skills_in_two_processes_returns_loadable_agents(tmp_path) -> None:
    tiny = {"episodes": 3, "max_steps": 5, "demo_episodes": 1, "chain_prob": 0.0}
    configs = {
        "rotate_left": default_config("rotate_left", **tiny),
        "lower": default_config("lower", **tiny, algorithm="Sarsa"),
    }
    results = train_skills(["rotate_left", "lower"], configs, out_dir=tmp_path, workers=2)
    assert list(results) == ["rotate_left", "lower"]
    for skill, res in results.items():
        path = tmp_path / f"{skill}.npz"
        assert res.path == path and path.exists()
        meta = json.loads(path.with_suffix(".json").read_text())
        assert meta["skill"] == skill and meta["config"] == configs[skill].to_dict()
        again = load_agent(path)
        assert isinstance(again, TabularAgent) and len(res.episodes) == 3
        assert again.table.n_rows == res.agent.table.n_rows > 0
    assert isinstance(results["rotate_left"].agent, QLambda)
    assert type(results["lower"].agent).__name__ == "Sarsa"


def test_action_budget_gives_the_same_bytes_whatever_the_workers(tmp_path) -> None:
    budget = 40
    tiny = {"episodes": 1000, "max_actions": budget, "max_steps": 8, "demo_episodes": 1}
    skills = ["lift", "rotate_right"]
    configs = {s: default_config(s, **tiny) for s in skills}
    one = train_skills(skills, configs, out_dir=tmp_path / "one", workers=1)
    two = train_skills(skills, configs, out_dir=tmp_path / "two", workers=2)
    for s in skills:
        assert (tmp_path / "one" / f"{s}.npz").read_bytes() == (
            tmp_path / "two" / f"{s}.npz"
        ).read_bytes()
        lengths = one[s].episodes.lengths  # stopped after the episode that reached the budget
        assert lengths.sum() >= budget > lengths[:-1].sum()
        assert np.array_equal(lengths, two[s].episodes.lengths)


def test_train_skills_rejects_bad_requests(tmp_path) -> None:
    with pytest.raises(ValueError, match="unknown skill"):
        train_skills(["lift", "twirl"], out_dir=tmp_path)
    with pytest.raises(ValueError, match="duplicate"):
        train_skills(["lift", "lift"], out_dir=tmp_path)
    with pytest.raises(ValueError, match="not being trained"):
        train_skills(["lift"], {"lower": default_config("lower")}, out_dir=tmp_path)


def test_chain_options_can_end_back_at_the_grasp_levels() -> None:
    gaits = {s: HandCodedSkill(s) for s in ("rotate_x_pos", "rotate_right")}
    c = evaluate_chain(
        gaits, 1, seed=0, options_per_episode=3, option_steps=(4, 40), end_at_grasp=True
    )
    assert c.options == 3 and c.drops == 0
    cycle = len(SCRIPTS["rotate_x_pos"].cycle)
    assert cycle == len(SCRIPTS["rotate_right"].cycle)  # both gaits: 6-action cycles
    assert c.actions % cycle == 0 and c.actions <= 3 * 2 * cycle  # whole gait cycles
    only_x = evaluate_chain(
        {"rotate_x_pos": HandCodedSkill("rotate_x_pos")},
        1,
        seed=0,
        options_per_episode=3,
        option_steps=(4, 40),
        end_at_grasp=True,
    )
    assert only_x.actions == 3 * cycle and only_x.progress_per_action["rotate_x_pos"] > 1.0
    with pytest.raises(ValueError, match="rotation"):
        evaluate_chain({"lift": HandCodedSkill("lift")}, 1, seed=0)
