"""Options learn in the task, on its cost: the accounting of a run, the cost to go, the loop."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from dexgrip.agents import QLearning
from dexgrip.envs.actions import N_ACTIONS
from dexgrip.envs.scripted import HandCodedSkill
from dexgrip.hierarchy.observation import N_STATES
from dexgrip.hierarchy.options import learned_defaults
from dexgrip.training.demonstrations import replay_backwards
from dexgrip.training.in_task import (
    CostToGo,
    OptionLearner,
    fill_unvisited,
    gait_in_task,
    measure_cost_to_go,
    run_in_task,
    task_option_space,
)

BOTH = {**learned_defaults("rotate_y_neg"), "observation": "both"}


def _agent(**kw: object) -> QLearning:
    args = {"alpha": 0.2, "gamma": 1.0, "epsilon": 0.1, "q_init": -100.0, "seed": 3, **kw}
    return QLearning(task_option_space("both"), spaces.Discrete(N_ACTIONS), **args)  # type: ignore[arg-type]


def _obs(level: int) -> np.ndarray:
    return np.full(24, level, dtype=np.int64)


def _flat_cost(value: float = 10.0, failed: float = 500.0) -> CostToGo:
    return CostToGo(np.full(N_STATES, value), np.ones(N_STATES, dtype=np.int64), failed)


def test_the_cost_to_go_is_zero_at_the_goal_and_a_failed_task_for_a_drop_or_a_lost_ball() -> None:
    costs = np.arange(N_STATES, dtype=float)
    cost = CostToGo(costs, np.ones(N_STATES, dtype=np.int64), 400.0)
    assert cost.after(7, success=False, lost=False) == 7.0
    assert cost.after(7, success=True, lost=False) == 0.0
    assert cost.after(7, success=False, lost=True) == 400.0
    # a drop costs a failed task, whatever state it hands over
    assert cost.after(7, success=False, lost=False, dropped=True) == 400.0


def test_a_state_no_task_passed_gets_the_largest_cost_of_its_height() -> None:
    sums = np.zeros(N_STATES)
    visits = np.zeros(N_STATES)
    sums[[11, 12]], visits[[11, 12]] = [30.0, 100.0], [3, 4]  # medium: means 10 and 25
    sums[0], visits[0] = 80.0, 1  # down
    costs = fill_unvisited(sums, visits)
    assert costs[11] == 10.0 and costs[12] == 25.0
    assert set(costs[13:22]) == {25.0}  # the other medium states
    assert set(costs[1:11]) == {80.0}
    assert set(costs[22:]) == {80.0}  # no high state seen: the largest of all


def test_a_demonstrated_run_pays_its_steps_and_the_cost_to_go_of_its_end() -> None:
    agent = _agent()
    learner = OptionLearner(agent, gait=HandCodedSkill("rotate_y_neg"))
    learner.reset()
    for level in (1, 2, 3):
        learner.act(_obs(level))
    stats = learner.finish(duration=5, cost_to_go=10.0)  # 3 actions + 2 homing steps
    (path,) = learner.demonstrations
    rewards = [r for _, _, r, _, _ in path]
    assert rewards == [-1.0, -1.0, -13.0] and [t for *_, t in path] == [False, False, True]
    assert stats.return_ == -15.0 and stats.length == 3
    assert not learner.running


def test_a_learned_run_backs_up_the_task_cost() -> None:
    agent = _agent(alpha=1.0, epsilon=0.0)
    learner = OptionLearner(agent)
    learner.reset()
    action = learner.act(_obs(2))
    learner.finish(duration=2, cost_to_go=4.0)  # one action, one homing step
    assert agent.q_values(_obs(2))[action] == -6.0
    assert agent.episodes == 1


def test_learning_in_the_task_stops_at_its_budget_of_actions() -> None:
    learner = OptionLearner(_agent())
    stats = run_in_task(
        "rotate_y_neg", learner, _flat_cost(), runs=10**6, max_actions=6, seed=5, option_kwargs=BOTH
    )
    lengths = [s.length for s in stats]
    assert sum(lengths) >= 6 and sum(lengths[:-1]) < 6
    assert [s.episode for s in stats] == list(range(len(stats)))
    # a run's return is minus its low-level steps (at least its actions) and the cost to go
    assert all(s.return_ <= -s.length for s in stats)


def test_the_gait_seeds_its_own_actions_as_the_greedy_ones() -> None:
    agent = _agent()
    learner = OptionLearner(agent, gait=HandCodedSkill("rotate_y_neg"))
    run_in_task(
        "rotate_y_neg", learner, _flat_cost(), runs=4, max_actions=None, seed=5, option_kwargs=BOTH
    )
    replay_backwards(agent, learner.demonstrations, sweeps=3, alpha=0.5)
    shown: dict[int, set[int]] = {}
    for path in learner.demonstrations:
        for state, action, *_ in path:
            shown.setdefault(state, set()).add(action)
    assert len(learner.demonstrations) == 4 and shown
    for state, actions in shown.items():
        assert int(np.argmax(agent.table.values(agent.table.find(state)))) in actions


def test_gait_in_task_reports_what_it_replayed() -> None:
    agent = _agent()
    demo = gait_in_task(
        "rotate_y_neg", agent, _flat_cost(), 2, sweeps=1, alpha=0.5, seed=5, option_kwargs=BOTH
    )
    assert demo["transitions"] >= 2 and demo["states"] == agent.table.n_rows
    assert demo["mean_return"] <= -10.0 - 1  # at least one step and the cost to go


def test_lower_cannot_learn_in_the_task() -> None:
    with pytest.raises(ValueError, match="cannot learn in the task"):
        run_in_task("lower", OptionLearner(_agent()), _flat_cost(), runs=1, max_actions=1, seed=0)


def test_the_measured_cost_to_go_counts_every_option_boundary() -> None:
    cost = measure_cost_to_go(3, seed=11)
    assert cost.costs.shape == (N_STATES,) and cost.visits.sum() >= 3
    assert np.all(cost.costs >= 0) and cost.failed_cost > 0
    with pytest.raises(ValueError, match="tasks must be >= 1"):
        measure_cost_to_go(0, seed=0)


def test_a_skill_learned_in_the_task_is_the_same_from_the_same_seed() -> None:
    from dexgrip.training.skill_config import default_config
    from dexgrip.training.skill_trainer import skill_record, train_skill

    cfg = default_config(
        "rotate_x_pos", objective="task", max_actions=25, demo_episodes=2, cost_tasks=2
    )
    first, second = train_skill("rotate_x_pos", cfg), train_skill("rotate_x_pos", cfg)
    assert first.episodes.lengths.sum() >= 25 and first.demo["transitions"] >= 2
    np.testing.assert_array_equal(first.episodes.returns, second.episodes.returns)
    for a, b in zip(first.agent._arrays().values(), second.agent._arrays().values(), strict=True):
        np.testing.assert_array_equal(a, b)
    record = skill_record(first)
    assert record["config"]["objective"] == "task" and len(record["cost_to_go"]["costs"]) == 33
    assert first.agent.labels["skill"] == "rotate_x_pos"
    with pytest.raises(ValueError, match="takes no env_kwargs"):
        train_skill("rotate_x_pos", cfg, env_kwargs={"lift_height": 0.05})
