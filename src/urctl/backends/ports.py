"""The TCP ports every UR controller serves (fixed numbers): what the rtde backend connects
to and what ``urctl controller`` serves. The primary interface's port is the calibration
reader's (:data:`urctl.calibration.primary.PRIMARY_PORT`)."""

from __future__ import annotations

__all__ = ["DASHBOARD_PORT", "RTDE_PORT", "SCRIPT_PORT", "SECONDARY_PORT"]

#: RTDE port of every UR controller (fixed; ur_rtde connects to it).
RTDE_PORT = 30004
#: Dashboard server port (ur_rtde's control interface connects to it).
DASHBOARD_PORT = 29999
#: Real-time script port ur_rtde 1.5+ uploads its control script to.
SCRIPT_PORT = 30003
#: The secondary client interface: it takes URScript programs as the script port does.
SECONDARY_PORT = 30002
