"""The MJCF model: golden counts, keyframes, stability, sensors (issue 2)."""

from __future__ import annotations

import re
import shutil
from dataclasses import fields
from pathlib import Path

import mujoco
import numpy as np
import pytest

import dexgrip
from dexgrip import _paths
from dexgrip import constants as C
from dexgrip.backends import MujocoBackend, PhysicsRanges, SensorNoise, SensorProfile
from dexgrip.backends import model_facts as facts

SCENES = tuple(C.SCENES)
MODEL_DOC = Path(__file__).resolve().parents[1] / "docs" / "model.md"


@pytest.fixture(params=SCENES)
def scene(request: pytest.FixtureRequest) -> str:
    return request.param


def load(scene: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(dexgrip.model_path(scene)))


def test_golden_counts(scene: str) -> None:
    m = load(scene)
    assert (m.nq, m.nv, m.nu, m.na) == (19, 18, 12, 12)  # 12 hinges + free ball; filter acts
    assert m.nsensor == 12 + 1 + 3  # encoders, IR distance, IMU quat/gyro/accel
    assert m.nkey == 2
    assert [m.actuator(i).name for i in range(m.nu)] == list(C.ACTOR_NAMES)
    assert [m.joint(i).name for i in range(12)] == list(C.ACTOR_NAMES)


def test_actuators_are_pneumatic_lags(scene: str) -> None:
    m = load(scene)
    assert np.all(m.actuator_dyntype == mujoco.mjtDyn.mjDYN_FILTEREXACT)
    np.testing.assert_allclose(m.actuator_dynprm[:, 0], 0.05)  # time constant, s
    np.testing.assert_allclose(m.actuator_forcerange, np.tile([-0.6, 0.6], (12, 1)))
    joint_ranges = m.jnt_range[:12]
    np.testing.assert_allclose(m.actuator_ctrlrange, joint_ranges)
    assert np.all(m.dof_damping[:12] > 0)


def test_finger_tips_are_soft_and_twistable(scene: str) -> None:
    m = load(scene)
    for f in range(1, 5):
        g = m.geom(f"finger{f}_tip_collision")
        assert g.condim[0] >= 4 and g.friction[0] >= 0.8
        assert g.solref[0] >= 0.005  # softer than the rigid parts
    visual = [m.geom(i) for i in range(m.ngeom) if m.geom(i).group[0] == 2]
    assert visual and all(g.contype[0] == 0 and g.conaffinity[0] == 0 for g in visual)


@pytest.mark.parametrize("posture", C.POSTURES)
def test_keyframes_have_valid_activations(scene: str, posture: str) -> None:
    with MujocoBackend(scene) as b:
        b.reset(posture)
        assert np.isfinite(b.data.act).all()
        np.testing.assert_allclose(b.data.act, b.data.ctrl, atol=0.05)


def test_grasp_holds_ball_clear_of_bottom_for_5_s(scene: str) -> None:
    with MujocoBackend(scene) as b:
        state = b.reset("grasp")
        rest_height = MujocoBackend(scene).reset("rest").ball_height
        targets = state.actor_targets
        for _ in range(round(5.0 / b.control_period)):
            b.command(targets)
            state = b.advance()
            truth = b.ground_truth()
            assert not truth.touching_floor
            assert truth.tip_contacts >= 3
        if scene == "upright":
            assert state.ball_height > rest_height + 0.01  # lifted > 1 cm above the seat
        assert b.warnings() == {}


def test_random_targets_for_60_s_stay_healthy(scene: str) -> None:
    rng = np.random.default_rng(0)
    with MujocoBackend(scene) as b:
        for posture in C.POSTURES:
            b.reset(posture)
            for _ in range(round(30.0 / b.control_period)):
                b.command(rng.uniform(b.actor_low, b.actor_high))
                b.advance()
                assert np.isfinite(b.data.qpos).all() and np.isfinite(b.data.act).all()
            assert b.warnings() == {}


def test_height_sensor_reads_true_height_within_2_mm() -> None:
    with MujocoBackend("upright") as b:
        for posture in C.POSTURES:
            state = b.reset(posture)
            for _ in range(5):
                state = b.advance()
                sensor_z = b.data.site_xpos[b.model.site("ir_sensor").id][2]
                true = b.ground_truth().ball_position[2] - 0.04 - sensor_z
                assert abs(state.ball_height - true) < 0.002


def test_height_sensor_saturates_without_ball() -> None:
    with MujocoBackend("upright") as b:
        b.reset("rest")
        b.data.qpos[b._ball_qadr : b._ball_qadr + 3] = [0.5, 0.5, 0.04]  # ball off the hand
        mujoco.mj_forward(b.model, b.data)
        assert b.read().ball_height == pytest.approx(0.3)


def test_imu_equals_true_orientation_with_noise_off() -> None:
    rng = np.random.default_rng(3)
    with MujocoBackend("upright") as b:
        q = rng.normal(size=4)
        state = b.reset("grasp", ball_quat=q)
        for _ in range(3):
            state = b.advance()
            truth = b.ground_truth().ball_quat
            assert abs(abs(np.dot(state.ball_quat, truth)) - 1.0) < 1e-9
        np.testing.assert_allclose(
            dexgrip.rotations.euler_to_matrix(state.ball_euler),
            dexgrip.rotations.quat_to_matrix(state.ball_quat),
            atol=1e-9,
        )


def test_same_seed_same_commands_same_states() -> None:
    noise = SensorNoise(encoder=0.01, height=0.001, imu_angle=0.02, gyro=0.01, accel=0.1)
    rng = np.random.default_rng(1)
    commands = rng.uniform(-0.3, 0.9, size=(20, 12))

    def run(seed: int) -> list[np.ndarray]:
        with MujocoBackend(noise=noise, seed=seed) as b:
            out = [b.reset("grasp").actor_positions]
            for c in commands:
                b.command(c)
                s = b.advance()
                out += [s.actor_positions, s.ball_quat, np.array([s.ball_height])]
            return out

    a, b_, c = run(7), run(7), run(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b_, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_offscreen_frame_renders() -> None:
    with MujocoBackend("upright") as b:
        b.reset("grasp")
        try:
            frame = b.render(160, 120, camera="front")
        except Exception as exc:  # pragma: no cover - depends on the machine's GL
            pytest.skip(f"no OpenGL context for offscreen rendering here: {exc}")
        assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
        assert frame.std() > 5  # not a blank image


def doc_block(name: str) -> str:
    """The generated block ``name`` of docs/model.md (between its start and end markers)."""
    text = MODEL_DOC.read_text(encoding="utf-8")
    found = re.search(rf"<!-- {name}:start -->\n(.*?)<!-- {name}:end -->", text, re.DOTALL)
    assert found, f"docs/model.md has no {name} block"
    return found.group(1)


def test_model_table_in_docs_matches_compiled_model() -> None:
    assert doc_block("model-table") == facts.markdown_table(), (
        "docs/model.md is stale: run python tools/model_table.py"
    )


def test_sensor_table_in_docs_matches_realistic_profile() -> None:
    assert set(facts.SENSOR_SOURCES) == {f.name for f in fields(SensorProfile)}
    assert doc_block("sensor-table") == facts.sensor_table(), (
        "docs/model.md is stale: run python tools/model_table.py"
    )


def test_model_table_sees_an_xml_edit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    models = tmp_path / "models"
    shutil.copytree(_paths.models_dir(), models)
    ball = models / "ball.xml"
    text = ball.read_text(encoding="utf-8")
    assert 'mass="0.1"' in text
    ball.write_text(text.replace('mass="0.1"', 'mass="0.12"'), encoding="utf-8")
    monkeypatch.setattr(_paths, "_PACKAGE_MODELS", models)
    mass = {f.quantity: f.value for f in facts.model_facts("upright")}["ball mass"]
    assert mass == pytest.approx(0.12)
    assert doc_block("model-table") != facts.markdown_table()


def _moves(spec_body: mujoco.MjsBody) -> bool:
    """True when the body or one of its ancestors has a joint (its mass matters)."""
    body = spec_body
    while body is not None and body.name != "world":
        if body.joints:
            return True
        body = body.parent
    return False


def test_physical_sanity(scene: str) -> None:
    m = load(scene)
    ball = m.body(C.BALL_BODY)
    assert ball.mass[0] == pytest.approx(0.1)
    # MuJoCo raises any contact time constant below 2 timesteps to 2 timesteps, silently.
    floor = 2 * m.opt.timestep
    soft = {m.geom(g).name: m.geom_solref[g, 0] for g in range(m.ngeom)}
    assert all(v >= floor - 1e-12 for v in soft.values()), (floor, soft)
    assert np.all(m.jnt_solref[:, 0] >= floor - 1e-12)
    # torsional friction is a length: below the tip's radius, even at the randomised maximum
    tip_radius = 0.011
    for g in facts.tip_geoms(m):
        assert m.geom_size[g, 0] == pytest.approx(tip_radius)
        assert m.geom_friction[g, 1] * PhysicsRanges().tip_torsion[1] < tip_radius
    # every visual geom of a moving body is massless, or its body's mass comes from <inertial>
    spec = mujoco.MjSpec.from_file(str(dexgrip.model_path(scene)))
    for geom in spec.geoms:
        if geom.group == 2 and _moves(geom.parent):
            assert geom.mass == 0 or geom.parent.explicitinertial, geom.name
    ball_spec = spec.body(C.BALL_BODY)
    assert ball_spec.explicitinertial and ball_spec.mass == pytest.approx(ball.mass[0])
    np.testing.assert_allclose(ball.inertia, ball_spec.inertia)
