"""Control: step laws of the four schemes, the shared loop and the safety checks."""

from urctl.control.loop import Controller, MoveLog, MoveResult
from urctl.control.safety import SafetyConfig, SafetyFilter, check_goal, table_clearance
from urctl.control.schemes import METHODS, ControlParams

__all__ = [
    "METHODS",
    "ControlParams",
    "Controller",
    "MoveLog",
    "MoveResult",
    "SafetyConfig",
    "SafetyFilter",
    "check_goal",
    "table_clearance",
]
