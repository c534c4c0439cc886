"""The hierarchy: frozen options and the high-level orientation task over them."""

from dexgrip.hierarchy.observation import (
    HEIGHT_STATES,
    N_STATES,
    ORIENTATION_STATES,
    HighLevelObserver,
    HighLevelState,
)
from dexgrip.hierarchy.options import Option, OptionSet, OptionSetError, hand_coded_option
from dexgrip.hierarchy.orient_env import OrientEnv
from dexgrip.hierarchy.symmetry import mirror_symmetry

__all__ = [
    "HEIGHT_STATES",
    "N_STATES",
    "ORIENTATION_STATES",
    "HighLevelObserver",
    "HighLevelState",
    "Option",
    "OptionSet",
    "OptionSetError",
    "OrientEnv",
    "hand_coded_option",
    "mirror_symmetry",
]
