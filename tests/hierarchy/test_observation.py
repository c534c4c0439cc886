"""High-level state: quadrants of eq. (2), on-top and heading (issue 6)."""

import math

import numpy as np
import pytest

from dexgrip.hierarchy.observation import (
    N_STATES,
    HighLevelObserver,
    _quadrant,
    finite_euler,
)
from dexgrip.rotations import quat_to_euler

OBS = HighLevelObserver()


@pytest.mark.parametrize(
    ("euler", "orientation"),
    [
        ((0.0, 0.0, 0.0), "top_ok"),
        ((-1.4, 0.0, 0.0), "q1_high"),  # roll -80 deg: logo to +y, rotate_x_pos raises it
        ((0.0, -1.4, 0.0), "q2_high"),  # pitch -80 deg: logo to -x
        ((1.4, 0.0, 0.0), "q3_high"),
        ((0.0, 1.4, 0.0), "q4_high"),
        ((-2.0, 0.0, 0.0), "q1_low"),  # past the equator
        ((0.0, 2.0, 0.0), "q4_low"),
        ((0.0, 0.0, math.radians(50)), "top_ccw"),  # on top, turned 50 deg anticlockwise
        ((0.0, 0.0, math.radians(-50)), "top_cw"),
        ((0.0, 0.0, math.radians(24)), "top_ok"),
        ((0.0, 0.0, math.radians(27)), "top_ccw"),  # inside the goal, outside the state band
    ],
)
def test_orientation_states(euler: tuple, orientation: str) -> None:
    assert OBS.observe(0.09, euler).orientation == orientation


def test_heights_and_index() -> None:
    assert OBS.observe(0.075, (0, 0, 0)).height == "down"
    assert OBS.observe(0.090, (0, 0, 0)).height == "medium"
    assert OBS.observe(0.105, (0, 0, 0)).height == "high"
    indices = {
        OBS.observe(h, e).index
        for h in (0.07, 0.09, 0.11)
        for e in [
            (0, 0, 0),
            (0, 0, 1),
            (0, 0, -1),
            (1.2, 0, 0),
            (-1.2, 0, 0),
            (0, 1.2, 0),
            (0, -1.2, 0),
            (2.0, 0, 0),
            (-2.0, 0, 0),
            (0, 2.0, 0),
            (0, -2.0, 0),
        ]
    }
    assert indices == set(range(N_STATES))


def test_success_needs_ball_held() -> None:
    assert OBS.success(OBS.observe(0.09, (0, 0, 0)))
    assert not OBS.success(OBS.observe(0.07, (0, 0, 0)))
    tilted = (math.radians(16), 0, 0)
    assert not OBS.success(OBS.observe(0.09, tilted))
    # a reading inside the tolerance but not the margin inside it is no success: sensor
    # errors up to the margin cannot declare a goal the ball truly misses
    near = OBS.observe(0.09, (math.radians(14), 0, 0))
    assert not OBS.success(near) and near.orientation != "top_ok"
    assert not OBS.success(OBS.observe(0.09, (0, 0, math.radians(29))))
    assert OBS.success(OBS.observe(0.09, (math.radians(9.9), 0, math.radians(24.9))))
    kept = OBS.observe(0.09, (math.radians(14), 0, 0), previous=OBS.observe(0.09, (0, 0, 0)))
    assert kept.orientation == "top_ok"  # once entered, the state holds to the tolerance,
    assert not OBS.success(kept)  # but a success is read margin-deep only
    assert OBS.within_tolerances(75.1, 29.9) and not OBS.within_tolerances(74.9, 0.0)


def test_the_goal_band_widens_only_while_the_ball_stays_held() -> None:
    on_seat = OBS.observe(0.075, (0, 0, 0))  # top_ok, but lying on the seat
    lifted = OBS.observe(0.09, (math.radians(14), 0, 0), previous=on_seat)
    assert not OBS.success(lifted)  # 14 deg: outside the 10 deg entry band
    held = OBS.observe(0.09, (0, 0, 0))
    assert OBS.observe(0.09, (math.radians(14), 0, 0), previous=held).orientation == "top_ok"


def test_top_ok_is_entered_margin_deep_in_both_bands() -> None:
    turned = OBS.observe(0.09, (0, 0, math.radians(60)))
    assert turned.orientation in ("top_ccw", "top_cw")
    # a twist brings the heading in but tilts the target out to 14.5 deg: not yet the goal
    tilted = OBS.observe(0.09, (math.radians(14.5), 0, 0), previous=turned)
    assert tilted.orientation.startswith("q") and not OBS.success(tilted)
    deep = OBS.observe(0.09, (math.radians(9.5), 0, 0), previous=turned)
    assert deep.orientation == "top_ok" and OBS.success(deep)


def test_held_ball_goes_down_only_below_the_height_margin() -> None:
    obs = HighLevelObserver(height_margin=0.003)
    held = obs.observe(0.09, (0, 0, 0))
    assert obs.observe(0.0815, (0, 0, 0), previous=held).held  # IR noise below gamma
    assert not obs.observe(0.0795, (0, 0, 0), previous=held).held
    assert not obs.observe(0.0815, (0, 0, 0)).held  # a ball not held yet needs gamma


def test_quadrant_boundaries_are_diagonals() -> None:
    assert [_quadrant(a) for a in (44.9, 45.1, 134.9, 135.1, -135.1, -44.9)] == [4, 1, 1, 2, 2, 4]


def facing(azimuth: float, elevation: float) -> np.ndarray:
    """Euler angles (rad) that turn the logo (ball +z) to ``azimuth``/``elevation`` (deg)."""
    az, el = math.radians(azimuth), math.radians(elevation)
    target = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    axis = np.cross([0.0, 0.0, 1.0], target)
    axis /= np.linalg.norm(axis)
    half = math.acos(target[2]) / 2
    return quat_to_euler(np.concatenate(([math.cos(half)], math.sin(half) * axis)))


def test_facing_helper_points_the_logo() -> None:
    state = OBS.observe(0.09, facing(50.0, 20.0))
    assert state.azimuth == pytest.approx(50.0) and state.elevation == pytest.approx(20.0)


def test_quadrants_have_hysteresis_past_the_diagonal() -> None:
    """A target stays in its quadrant until quadrant_margin (10 deg) past the diagonal."""
    obs = HighLevelObserver(quadrant_margin=10.0)
    assert obs.observe(0.09, facing(50.0, 20.0)).orientation == "q1_high"  # fresh: diagonals
    in_q4 = obs.observe(0.09, facing(30.0, -20.0))
    assert in_q4.orientation == "q4_low"
    kept = obs.observe(0.09, facing(54.0, 20.0), previous=in_q4)
    assert kept.orientation == "q4_high"  # quadrant kept, hemisphere updated
    assert obs.observe(0.09, facing(56.0, 20.0), previous=kept).orientation == "q1_high"
    assert obs.observe(0.09, facing(-54.0, 20.0), previous=kept).orientation == "q4_high"
    assert obs.observe(0.09, facing(-56.0, 20.0), previous=kept).orientation == "q3_high"
    # from on top the quadrant is read afresh; without a margin the diagonals decide alone
    on_top = obs.observe(0.09, (0.0, 0.0, 0.0))
    assert obs.observe(0.09, facing(50.0, 60.0), previous=on_top).orientation == "q1_high"
    assert OBS.quadrant_margin == 0.0  # the default: the diagonals decide alone
    assert OBS.observe(0.09, facing(46.0, 20.0), previous=in_q4).orientation == "q1_high"


def test_nan_orientation_keeps_the_last_valid_reading() -> None:
    last = np.array([0.1, 0.2, 0.3])
    e, glitch = finite_euler([np.nan, 0, 0], last)
    assert glitch and np.array_equal(e, last)
    e, glitch = finite_euler([0.0, 0.0, 0.5], last)
    assert not glitch and e[2] == 0.5


def test_bad_thresholds() -> None:
    with pytest.raises(ValueError, match="lift_height"):
        HighLevelObserver(lift_height=0.2)
    with pytest.raises(ValueError, match="top_tolerance"):
        HighLevelObserver(top_tolerance=0.0)
    for bad in (-1.0, 45.0):
        with pytest.raises(ValueError, match="quadrant_margin"):
            HighLevelObserver(quadrant_margin=bad)
