"""The table updates training makes from outside an agent's own ``step``: demonstrations
(``q_learning_backup``) and the pause tie-break (``add_bonus``), against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from dexgrip.agents import QLambda, QLearning


def _agent(q_init: float = 0.0) -> QLearning:
    return QLearning(
        spaces.Discrete(4), spaces.Discrete(3), alpha=0.1, gamma=0.5, epsilon=0.0, q_init=q_init
    )


def test_q_learning_backup_moves_towards_the_bootstrapped_target() -> None:
    agent = _agent()
    agent.q_learning_backup(2, 1, 1.0, 3, False, 0.5)  # Q(3, .) = 0: target 1
    assert agent.q_values(2)[1] == pytest.approx(0.5)
    agent.q_learning_backup(1, 0, 0.0, 2, False, 0.5)  # target 0.5 * max Q(2, .) = 0.25
    assert agent.q_values(1)[0] == pytest.approx(0.125)
    agent.q_learning_backup(2, 1, -2.0, 0, True, 1.0)  # terminal: target is the reward
    assert agent.q_values(2)[1] == pytest.approx(-2.0)
    np.testing.assert_array_equal(agent.q_values(3), np.zeros(3))  # s' is only read


def test_add_bonus_only_where_the_value_is_still_q_init() -> None:
    agent = QLambda(
        spaces.Discrete(4), spaces.Discrete(3), alpha=0.1, gamma=0.5, epsilon=0.0, q_init=1.0
    )
    agent.q_learning_backup(0, 2, 3.0, 1, True, 0.5)  # Q(0, 2) = 2: learned
    agent.q_learning_backup(1, 0, 1.0, 2, True, 0.5)  # Q(1, 0) = 1 = q_init; Q(1, 2) untried
    assert agent.add_bonus(2, 1e-3) == 1  # state 1 only
    assert agent.q_values(0)[2] == pytest.approx(2.0)
    assert agent.q_values(1)[2] == pytest.approx(1.001)
    assert agent.add_bonus(2, 1e-3) == 0


def test_add_bonus_visits_the_stored_states_of_a_dense_table() -> None:
    agent = QLearning(
        spaces.Discrete(6), spaces.Discrete(2), alpha=0.1, gamma=0.5, epsilon=0.0, table="dense"
    )
    agent.q_learning_backup(4, 0, 1.0, 5, True, 0.5)  # only state 4 is stored
    assert agent.add_bonus(1, 0.25) == 1
    assert agent.q_values(4)[1] == pytest.approx(0.25)
    assert agent.q_values(0)[1] == 0.0
