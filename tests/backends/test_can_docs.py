"""docs/can_protocol.md carries tables generated from code and model: they must not drift."""

from __future__ import annotations

from pathlib import Path

import cantools
import numpy as np

from dexgrip.backends.can import postures, safety
from dexgrip.backends.can.protocol import DBC_PATH, FRAME_NAMES, PC_TX_IDS, FrameId

DOC = Path(__file__).resolve().parents[2] / "docs" / "can_protocol.md"


def _between(text: str, begin: str, end: str) -> str:
    return text[text.index(begin) : text.index(end) + len(end)]


def test_posture_table_matches_the_compiled_keyframes() -> None:
    """Fails when the keyframes change: run ``dexgrip hw postures --write
    docs/can_protocol.md``."""
    table = _between(DOC.read_text(), postures.TABLE_BEGIN, postures.TABLE_END)
    assert table == postures.markdown_table(postures.model_postures())
    rows = [ln for ln in table.splitlines() if ln.startswith("| ") and "`finger" in ln]
    grasp = [float(r.split("|")[3].split()[0]) for r in rows]
    np.testing.assert_allclose(grasp, postures.model_postures()["grasp"], atol=1e-4)


def test_fault_table_is_generated_from_the_code() -> None:
    """Fails when FAULT_TABLE changes: run ``dexgrip hw fault-table --write
    docs/can_protocol.md``."""
    table = _between(DOC.read_text(), safety.TABLE_BEGIN, safety.TABLE_END)
    assert table == safety.markdown_table()


def test_dbc_names_sender_and_receivers_of_every_frame() -> None:
    db = cantools.database.load_file(str(DBC_PATH))
    for fid, name in FRAME_NAMES.items():
        msg = db.get_message_by_name(name)
        want = {"PC"} if fid in PC_TX_IDS else {"CECX"}
        if fid == FrameId.EMERGENCY_STOP:
            want = {"PC", "CECX", "OPERATOR"}
        assert set(msg.senders) == want, name
        for sig in msg.signals:
            assert sig.receivers, f"{name}.{sig.name} has no receiver"
    assert "OPERATOR" in {n.name for n in db.nodes}
