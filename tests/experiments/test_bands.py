"""Confidence bands over seeds: the t quantile and the interval against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip.experiments.bands import (
    band,
    episodes_to_reach,
    final_values,
    t_critical,
    t_two_sided,
)

# Two-sided Student's t quantiles from printed tables (e.g. NIST/SEMATECH e-Handbook 1.3.6.7.2).
T_TABLE = {
    (1, 0.95): 12.706,
    (2, 0.95): 4.303,
    (4, 0.95): 2.776,
    (9, 0.95): 2.262,
    (29, 0.95): 2.045,
    (30, 0.95): 2.042,
    (100, 0.95): 1.984,
    (4, 0.90): 2.132,
    (4, 0.99): 4.604,
    (10, 0.99): 3.169,
}


@pytest.mark.parametrize(("df", "confidence"), sorted(T_TABLE))
def test_t_critical_matches_the_printed_table(df: int, confidence: float) -> None:
    assert t_critical(df, confidence) == pytest.approx(T_TABLE[df, confidence], abs=5e-4)


def test_t_two_sided_closed_forms() -> None:
    # df = 1 (Cauchy): 2 atan(t) / pi; df = 2: t / sqrt(t^2 + 2).
    for t in (0.3, 1.0, 2.0, 7.5):
        assert t_two_sided(t, 1) == pytest.approx(2.0 * math.atan(t) / math.pi, rel=1e-12)
        assert t_two_sided(t, 2) == pytest.approx(t / math.sqrt(t * t + 2.0), rel=1e-12)
    assert t_two_sided(0.0, 5) == 0.0
    assert t_critical(100_000) == pytest.approx(1.959964, abs=1e-4)  # the normal limit


def test_t_critical_agrees_with_scipy() -> None:
    stats = pytest.importorskip("scipy.stats")
    for df in (1, 2, 3, 5, 8, 17, 64, 333):
        for c in (0.8, 0.95, 0.999):
            assert t_critical(df, c) == pytest.approx(stats.t.ppf(0.5 + c / 2, df), rel=1e-9)


def test_band_of_five_seeds_by_hand() -> None:
    """Seeds 1..5 at one point: mean 3, s = sqrt(2.5), s / sqrt(5) = sqrt(0.5), so the half
    width is 2.7764451 * 0.7071068 = 1.9632432; the second point is twice the first."""
    values = np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0], [4.0, 8.0], [5.0, 10.0]])
    b = band(values)
    assert b.n == 5
    np.testing.assert_allclose(b.mean, [3.0, 6.0])
    np.testing.assert_allclose(b.high - b.mean, [1.9632432, 3.9264863], rtol=1e-6)
    np.testing.assert_allclose(b.mean - b.low, b.high - b.mean)


def test_band_of_two_seeds_and_of_one() -> None:
    b = band(np.array([0.0, 2.0]))  # s = sqrt(2), s / sqrt(2) = 1: half width t(1) = 12.7062
    assert float(b.high - b.mean) == pytest.approx(12.7062047, rel=1e-7)
    one = band(np.array([[1.0, 2.0, 3.0]]))
    np.testing.assert_array_equal(one.mean, [1.0, 2.0, 3.0])
    assert np.isnan(one.low).all() and np.isnan(one.high).all()
    constant = band(np.full((4, 3), 2.5))
    np.testing.assert_array_equal(constant.low, constant.high)


def test_final_values_and_episodes_to_reach() -> None:
    curves = np.array([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]])
    np.testing.assert_allclose(final_values(curves, 2), [3.5, 7.5])
    np.testing.assert_allclose(final_values(curves, 4), [2.5, 6.5])
    assert episodes_to_reach(np.array([1.0, 5.0, 9.0, 10.0]), 10.0, 25) == 75
    assert episodes_to_reach(np.array([9.5, 5.0, 10.0]), 10.0, 25) == 25
    assert episodes_to_reach(np.array([1.0, 2.0]), 10.0, 25) is None
    assert episodes_to_reach(np.array([-1.0, -0.5]), -0.5, 25) is None  # no positive final


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="df"):
        t_critical(0)
    with pytest.raises(ValueError, match="confidence"):
        t_critical(4, 1.0)
    with pytest.raises(ValueError, match="seeds"):
        band(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="blocks"):
        final_values(np.zeros((2, 3)), 4)
