"""dexgrip/Orient-v0 over the hand-coded options, and SMDP Q-learning (issue 6)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dexgrip
from dexgrip.agents import QLearning
from dexgrip.agents.smdp import SMDPQLearning
from dexgrip.backends import MujocoBackend
from dexgrip.hierarchy import OptionSet, OrientEnv
from dexgrip.hierarchy.observation import HEIGHT_STATES, ORIENTATION_STATES
from dexgrip.training import train
from dexgrip.training.hierarchical import evaluate_orient, train_orient

RULE = {"q1": 1, "q2": 2, "q3": 3, "q4": 4, "to": 0}


class RulePolicy:
    """The obvious high-level policy: lift when down, else turn the target's quadrant up."""

    def act(self, obs: int, greedy: bool = True) -> int:
        height = HEIGHT_STATES[int(obs) // len(ORIENTATION_STATES)]
        orientation = ORIENTATION_STATES[int(obs) % len(ORIENTATION_STATES)]
        if height == "down":
            return 0
        return {"top_ccw": 5, "top_cw": 6}.get(orientation, RULE[orientation[:2]])


def test_registered_spaces_and_check_env() -> None:
    env = gym.make("dexgrip/Orient-v0")
    assert env.action_space == gym.spaces.Discrete(8)
    assert env.observation_space == gym.spaces.Discrete(33)
    assert env.spec.max_episode_steps == 50
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_rule_policy_over_hand_coded_options_succeeds() -> None:
    env = gym.make("dexgrip/Orient-v0", start="mixed")
    results = evaluate_orient(env, RulePolicy(), 6, seed=11)
    assert results.success.all()
    assert results.drops.sum() == 0
    assert np.median(results.low_level_actions) < 150
    env.close()


def test_margins_reach_the_observer_from_the_training_config() -> None:
    from dexgrip.training.hierarchical import OrientTrainingConfig, make_orient_env

    env = make_orient_env(None, OrientTrainingConfig(margin=3.0, quadrant_margin=10.0))
    observer = env.unwrapped.observer
    assert (observer.margin, observer.quadrant_margin) == (3.0, 10.0)
    env.close()
    with pytest.raises(ValueError, match="quadrant_margin=50"):
        OrientEnv(quadrant_margin=50.0)


def test_same_seed_same_episode() -> None:
    def run() -> list:
        env = gym.make("dexgrip/Orient-v0")
        obs, _ = env.reset(seed=5)
        out = [int(obs)]
        for action in (0, 1, 5, 2):
            obs, r, term, trunc, info = env.step(action)
            out += [int(obs), r, info["duration"]]
            if term or trunc:
                break
        env.close()
        return out

    assert run() == run()


def test_info_counts_steps_and_drops() -> None:
    env = OrientEnv(start="grasp")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(7)  # lower: a deliberate descent is not a drop
    assert reward == -1.0 and info["duration"] >= 1 and info["drops"] == 0
    assert info["high_level_state"][0] == "down"
    _, _, _, _, info = env.step(0)  # lift again
    assert info["high_level_state"][0] != "down"
    assert info["low_level_steps"] >= 10
    env.close()


def test_twists_start_only_with_the_target_on_top() -> None:
    env = OrientEnv(start="grasp")
    _, info = env.reset(seed=0, options={"ball_quat": (0.0, 1.0, 0.0, 0.0)})  # logo down
    assert info["high_level_state"][1].endswith("_low")
    assert info["action_mask"].tolist() == [0, 1, 1, 1, 1, 0, 0, 1]
    before = env.backend.read().ball_quat
    _, reward, _, _, info = env.step(5)  # declined: one pause, the ball stays where it was
    assert (info["duration"], reward) == (1, -1.0)
    assert np.allclose(env.backend.read().ball_quat, before, atol=0.02)
    _, info = env.reset(seed=0, options={"ball_quat": (0.7071, 0.0, 0.0, 0.7071)})  # on top
    assert info["high_level_state"][1] in ("top_ccw", "top_cw")
    assert info["action_mask"].tolist() == [0, 1, 1, 1, 1, 1, 1, 1]
    _, _, _, _, info = env.step(5 if info["high_level_state"][1] == "top_ccw" else 6)
    assert info["duration"] > 1
    env.close()
    anywhere = OrientEnv(OptionSet.hand_coded(twist_initiation="held"))
    _, info = anywhere.reset(seed=0, options={"start": "grasp", "ball_quat": (0, 1, 0, 0)})
    assert info["action_mask"].tolist() == [0, 1, 1, 1, 1, 1, 1, 1]
    anywhere.close()


class GlitchyImu(MujocoBackend):
    """Every third reading's orientation is NaN, like a Bluetooth IMU glitch."""

    def read(self):
        state = super().read()
        if state.step % 3 == 2:
            object.__setattr__(state, "ball_euler", np.full(3, np.nan))
        return state


def test_nan_orientation_is_handled_not_crashed() -> None:
    env = OrientEnv(backend=GlitchyImu(), start="grasp")
    obs, _ = env.reset(seed=0)
    for _ in range(4):
        obs, _, term, _, info = env.step(RulePolicy().act(obs))
        assert env.observation_space.contains(obs)
        if term:
            break
    assert info["imu_glitches"] > 0
    env.close()


def test_smdp_with_one_step_options_is_q_learning() -> None:
    def tables(cls: type) -> np.ndarray:
        env = gym.make("FrozenLake-v1", is_slippery=True)
        agent = cls(
            env.observation_space, env.action_space, alpha=0.3, gamma=0.9, epsilon=0.2, seed=3
        )
        train(env, agent, 60, seed=3)
        return agent.table.to_array()

    np.testing.assert_array_equal(tables(QLearning), tables(SMDPQLearning))


def test_smdp_discounts_by_duration() -> None:
    space = gym.spaces.Discrete(2)
    agent = SMDPQLearning(space, space, alpha=1.0, gamma=0.5, epsilon=0.0, q_init=0.0, seed=0)
    agent.table.add_one(agent.table.row(1), 0, 8.0)  # Q(1, 0) = 8
    a = agent.start(0)
    agent.step(-1.0, 1, False, False, duration=3)
    assert agent.q_values(0)[a] == pytest.approx(-1.0 + 0.5**3 * 8.0)
    with pytest.raises(ValueError, match="duration"):
        agent.step(-1.0, 1, False, False, duration=0)


def test_high_level_training_leaves_skill_files_byte_identical(
    tmp_path: Path, make_agent_options
) -> None:
    folder = make_agent_options().save(tmp_path / "opts")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    env = gym.make("dexgrip/Orient-v0", options=folder)
    agent = SMDPQLearning(
        env.observation_space, env.action_space, alpha=0.5, gamma=0.99, epsilon=0.2, seed=0
    )
    train_orient(env, agent, 2, seed=0)
    env.close()
    assert before == {p.name: p.read_bytes() for p in folder.iterdir()}


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="unknown start"):
        OrientEnv(start="floating")
    with pytest.raises(ValueError, match="unknown reward"):
        OrientEnv(reward="sparse")
    with pytest.raises(TypeError, match="OptionSet"):
        OrientEnv(options=42)
    assert dexgrip.SKILLS[0] == "lift"


class _StrayPolicy:
    """Shifts pair 1 right and swings pair 2 forward, then pauses (as the default run's
    learned lift did once in 200 tasks): it never comes back to the grasp levels itself."""

    def reset(self) -> None:
        self.steps = 0

    def act(self, obs: object, greedy: bool = True) -> int:
        from dexgrip.envs.actions import pair_to_action

        self.steps += 1
        return pair_to_action(2, 3) if self.steps == 1 else pair_to_action(7, 7)


@pytest.mark.parametrize("home_at_end", [False, True])
def test_an_option_ending_off_the_grasp_levels_steps_back_when_told(home_at_end: bool) -> None:
    from dexgrip.hierarchy import Option

    options = list(OptionSet.hand_coded())
    x_pos = dexgrip.SKILLS.index("rotate_x_pos")
    options[x_pos] = Option(
        "rotate_x_pos", _StrayPolicy(), max_steps=6, home_at_end=home_at_end, source="agent"
    )
    env = OrientEnv(OptionSet(options), start="grasp")
    turned = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))  # on top, heading 90 deg off
    env.reset(seed=0, options={"ball_quat": turned})
    _, _, _, _, info = env.step(x_pos)
    _, after = env.skill_envs[dexgrip.SKILLS.index("rotate_y_pos")].continue_episode()
    at_home = bool((after["levels"] == env.home_levels).all())
    assert at_home == home_at_end
    assert info["duration"] == 6 + home_at_end  # one homing step undoes both moves
    assert info["drops"] == 0 and info["high_level_state"][1] == "top_ccw"  # no state change
    env.close()


def test_a_scene_whose_lifting_lowers_the_reading_is_refused() -> None:
    from dexgrip.backends import MujocoBackend

    with MujocoBackend(scene="top_mounted") as backend:
        with pytest.raises(ValueError, match="OrientEnv needs a scene.*'top_mounted'"):
            OrientEnv(backend=backend)


def test_an_option_pauses_while_the_goal_is_read_but_the_ball_still_turns() -> None:
    """``settle_steps``: a goal read while the IMU reads the ball turning is held with pauses
    (at most ``settle_steps``), and the pauses let a success be declared that the gait would
    otherwise have carried on past, so the tasks take fewer low-level actions in all."""
    from dexgrip.hierarchy.rule import QuadrantRulePolicy

    def run(settle_steps: int) -> tuple[list[tuple[int, bool, bool, bool]], np.ndarray]:
        env = OrientEnv(settle_steps=settle_steps)
        calls: list[tuple[int, bool, bool, bool]] = []  # pauses, goal, turning, then declared
        settle = env._settle

        def logged(skill_env: object) -> tuple:
            goal, turning = env.observer.success(env._hl), not env._still
            out = settle(skill_env)
            calls.append((out[0], goal, turning, env.observer.success(out[2]) and env._still))
            return out

        env._settle = logged  # type: ignore[method-assign]
        res = evaluate_orient(env, QuadrantRulePolicy(), 20, seed=21)
        env.close()
        return calls, res.low_level_actions

    calls, with_settle = run(2)
    assert calls, "no option reached the goal while the ball turned in 20 tasks"
    assert all(goal and turning and 1 <= pauses <= 2 for pauses, goal, turning, _ in calls)
    assert any(declared for *_, declared in calls)
    none, without = run(0)
    assert none == [] and with_settle.sum() < without.sum()  # fewer actions in all
    with pytest.raises(ValueError, match="settle_steps=-1"):
        OrientEnv(settle_steps=-1)
    with pytest.raises(ValueError, match="settle_steps=True"):
        OrientEnv(settle_steps=True)
    with pytest.raises(ValueError, match="settle_steps=1.5"):
        OrientEnv(settle_steps=1.5)  # type: ignore[arg-type]


def test_a_tilt_gait_stops_as_soon_as_the_target_reaches_the_top(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """``stop_on_top``: a tilt gait that brings the target on top mid-cycle stops there and
    steps home (unless that is the goal), instead of finishing its cycle and carrying the
    target past the top; the tasks take fewer low-level actions in all."""
    from dexgrip.hierarchy import Option
    from dexgrip.hierarchy.options import TILT_SKILLS, SettingsOnlyPolicy
    from dexgrip.hierarchy.rule import QuadrantRulePolicy

    now: dict[str, object] = {}  # the env and the state its running option started in
    stops: list[tuple[int, str]] = []  # a tilt's policy actions, and why it stopped
    may_stop = Option.may_stop

    def logged_stop(
        self: Option,
        steps: int,
        *,
        at_home: bool = True,
        to_top: bool = False,
        beside_top: bool = False,
    ) -> bool:
        stop = may_stop(self, steps, at_home=at_home, to_top=to_top, beside_top=beside_top)
        if stop and self.skill in TILT_SKILLS:
            env, before = now["env"], now["before"]
            entered = env._hl.on_top and not before.on_top  # type: ignore[attr-defined]
            stops.append((steps, "top" if entered else "beside" if beside_top else "change"))
        return stop

    monkeypatch.setattr(Option, "may_stop", logged_stop)

    def run(options: OptionSet) -> tuple[list[tuple[bool, bool]], np.ndarray]:
        env = OrientEnv(options)
        now["env"] = env
        ends: list[tuple[bool, bool]] = []  # tilt runs that stopped mid-cycle: home, goal
        run_option = env._run_option

        def logged(option: Option, skill_env: object, obs: np.ndarray, info: dict, before: object):
            now["before"], stopped = before, len(stops)
            steps, hl, fell, last = run_option(option, skill_env, obs, info, before)  # type: ignore[arg-type]
            if len(stops) > stopped and stops[-1][0] % 6:
                home = bool(np.array_equal(last["levels"], env.home_levels))
                ends.append((home, env.observer.success(hl)))
            return steps, hl, fell, last

        env._run_option = logged  # type: ignore[method-assign]
        res = evaluate_orient(env, QuadrantRulePolicy(), 20, seed=21)
        env.close()
        return ends, res.low_level_actions

    assert all(o.stop_on_top == (o.skill in TILT_SKILLS) for o in OptionSet.hand_coded())
    only_on_top = OptionSet.hand_coded().with_termination(stop_beside_top=90.0)
    ends, stopping = run(only_on_top)
    mid_cycle = [why for steps, why in stops if steps % 6]
    assert mid_cycle, "no tilt stopped mid-cycle in 20 tasks"
    assert set(mid_cycle) == {"top"}  # only a reading that entered the top stopped it so
    assert len(ends) == len(mid_cycle) and all(home or goal for home, goal in ends)
    stops.clear()
    ends, _ = run(OptionSet.hand_coded())  # the default gaits: on top or beside it
    mid_cycle = [(steps, why) for steps, why in stops if steps % 6]
    assert {why for _, why in mid_cycle} == {"top", "beside"}
    assert all(steps >= 3 for steps, why in mid_cycle if why == "beside")  # half a cycle
    assert len(ends) == len(mid_cycle) and all(home or goal for home, goal in ends)
    stops.clear()
    _, cycling = run(only_on_top.with_termination(stop_on_top=False))  # cycle ends only
    assert stops and all(steps % 6 == 0 for steps, _ in stops)
    assert stopping.sum() < cycling.sum()  # fewer actions in all
    settings = {"quantum": 6, "min_steps": 3}
    plain = Option("rotate_x_pos", SettingsOnlyPolicy(), **settings)
    on_top = Option("rotate_x_pos", SettingsOnlyPolicy(), stop_on_top=True, **settings)
    assert not plain.may_stop(4, to_top=True) and on_top.may_stop(4, to_top=True)
    assert not on_top.may_stop(4) and not on_top.may_stop(2, to_top=True)  # min_steps holds


def test_a_tilt_stops_where_the_target_passes_beside_the_top() -> None:
    """``stop_beside_top``: with faster actuators (``actuator_lag`` x 0.7) a y tilt's cycle
    can carry the target past the top band on one side; at the cycle's end it is down the far
    side in the opposite quadrant, and the two y tilts alternate until the task's 50 actions
    run out. Stopped mid-cycle where the target is read in an x quadrant, the x tilt takes
    over and the task succeeds."""
    from dexgrip.hierarchy import Option
    from dexgrip.hierarchy.observation import HighLevelState
    from dexgrip.hierarchy.options import BESIDE_TOP_ELEVATION, TILT_SKILLS, SettingsOnlyPolicy
    from dexgrip.hierarchy.rule import QuadrantRulePolicy
    from dexgrip.training.robustness import conditions
    from dexgrip.training.truth import true_success

    def state(orientation: str, elevation: float) -> HighLevelState:
        return HighLevelState("medium", orientation, elevation, 0.0, 0.0)

    assert state("q3_high", 75.0).quadrant == 3 and state("top_cw", 85.0).quadrant is None
    x_pos = Option("rotate_x_pos", SettingsOnlyPolicy(), stop_beside_top=70.0)  # turns q1 up
    assert x_pos.passes_beside_top(state("q2_high", 75.0))  # -x: the y tilts' quadrant
    assert x_pos.passes_beside_top(state("q4_high", 70.0))
    assert not x_pos.passes_beside_top(state("q1_high", 75.0))  # its own quadrant
    assert not x_pos.passes_beside_top(state("q3_high", 75.0))  # same axis: past the top
    y_neg = Option("rotate_y_neg", SettingsOnlyPolicy(), stop_beside_top=70.0)  # turns q4 up
    assert y_neg.passes_beside_top(state("q1_high", 80.0)) and y_neg.passes_beside_top(
        state("q3_high", 80.0)
    )
    assert not y_neg.passes_beside_top(state("q2_high", 80.0))
    assert not x_pos.passes_beside_top(state("q2_high", 65.0))  # too far down
    assert not x_pos.passes_beside_top(state("top_ccw", 85.0))
    off = Option("rotate_x_pos", SettingsOnlyPolicy())
    twist = Option("rotate_right", SettingsOnlyPolicy(), stop_beside_top=0.0)
    assert not off.passes_beside_top(state("q2_high", 89.0))
    assert not twist.passes_beside_top(state("q2_high", 89.0))  # tilts only
    assert x_pos.may_stop(1, at_home=False, beside_top=True)  # mid-cycle, off the grasp
    gait = OptionSet.hand_coded()[1]  # rotate_x_pos, a 6-action cycle
    assert not gait.may_stop(2, beside_top=True) and gait.may_stop(3, beside_top=True)
    assert gait.may_stop(7, beside_top=True) and not gait.may_stop(7)  # the wait is once
    with pytest.raises(ValueError, match="stop_beside_top=95"):
        Option("rotate_x_pos", SettingsOnlyPolicy(), stop_beside_top=95)
    with pytest.raises(TypeError, match="stop_beside_top=True"):
        Option("rotate_x_pos", SettingsOnlyPolicy(), stop_beside_top=True)

    tilts = [o.stop_beside_top for o in OptionSet.hand_coded() if o.skill in TILT_SKILLS]
    assert tilts == [BESIDE_TOP_ELEVATION] * 4
    lag = {c.name: c.ranges for c in conditions()}["actuator_lag=0.7"]

    def actions(options: OptionSet, seed: int) -> tuple[int, bool]:
        env = OrientEnv(options, randomize=lag, sensors="realistic")
        obs, _ = env.reset(seed=seed)
        policy, done, n = QuadrantRulePolicy(), False, 0
        while not done and n < 50:
            obs, _, done, _, _ = env.step(policy.act(obs))
            n += 1
        truth = bool(true_success(env))
        env.close()
        return n, truth

    for seed in (1056, 1067):  # two starts at that range end where the y tilts alternated
        assert actions(OptionSet.hand_coded().with_termination(stop_beside_top=90.0), seed) == (
            50,
            False,
        )
        n, truth = actions(OptionSet.hand_coded(), seed)
        assert truth and n <= 10
