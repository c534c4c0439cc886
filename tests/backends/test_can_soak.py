"""Fault-injection soak: random faults from the fault table over many control cycles, each ending
in its documented outcome, with no hang, no thread left and no command outside the limits on the
wire. Short here; ``-m slow`` runs 3000 cycles (``benchmarks/bench_can.py --soak`` longer)."""

from __future__ import annotations

import pytest

from dexgrip.backends.can.safety import FAULT_TABLE
from dexgrip.backends.can.testing import SOAK_KEYS, soak


def check(result: dict[str, object], cycles: int) -> None:
    assert result["cycles"] == cycles  # no hang: every cycle ran (the timeout guards the rest)
    assert result["mismatches"] == []
    assert result["outside_limits"] == [] and result["command_frames"] > cycles
    assert result["threads_left"] == []


def test_soaked_faults_are_rows_of_the_fault_table() -> None:
    rows = {c.key: c for c in FAULT_TABLE}
    assert set(SOAK_KEYS) <= set(rows)
    for c in FAULT_TABLE:  # an error is documented as one, a recovery is not called a hold
        if c.error is None:
            assert "hold" not in c.outcome, c.key
        else:
            assert "HardwareError" in c.outcome or "KeyboardInterrupt" in c.outcome, c.key


@pytest.mark.timeout(60)
def test_short_soak() -> None:
    result = soak(300, seed=3, fault_rate=0.1)
    check(result, 300)
    assert sum(result["counts"].values()) >= 15  # type: ignore[attr-defined]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_long_soak_every_fault() -> None:
    result = soak(3000, seed=4, fault_rate=0.1)
    check(result, 3000)
    assert all(n > 0 for n in result["counts"].values())  # type: ignore[attr-defined]
