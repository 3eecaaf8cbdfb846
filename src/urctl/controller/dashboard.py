"""The dashboard server (port 29999): one text line per command, one line per answer.

Answers are the real dashboard server's texts where ur_rtde's ``dashboard_client.cpp``
parses them (it compares ``play`` -> "Starting program", ``stop`` -> "Stopped",
``unlock protective stop`` -> "Protective stop releasing" exactly; ``running`` and
``is in remote control`` by the substring "true"; ``PolyscopeVersion`` by the regex
``\\d+.\\d+.\\d+.\\d+``; ``get serial number`` must be all digits). The others follow
UR's dashboard server manual as far as known; texts marked "unsure" below were not
checked against a real controller.
"""

from __future__ import annotations

import socket
from typing import TYPE_CHECKING

from urctl.controller.state import (
    ROBOT_IDLE,
    ROBOT_MODE_NAMES,
    ROBOT_POWER_OFF,
    ROBOT_RUNNING,
    SAFETY_NAMES,
    SAFETY_NORMAL,
    SAFETY_PROTECTIVE_STOP,
)
from urctl.controller.tcp import serve_lines

if TYPE_CHECKING:
    from urctl.controller.core import Controller

BANNER = "Connected: Universal Robots Dashboard Server"
#: Unsure: the exact text the e-Series dashboard gives in Local control.
NOT_IN_REMOTE = (
    "Command is not allowed due to safety reasons. Switch your robot to Remote control mode."
)
UNLOCK_TOO_EARLY = (
    "Cannot unlock protective stop until 5s after occurrence. "
    "Always inspect cause of protective stop before unlocking"
)
#: Commands refused while the robot is in Local control.
_REMOTE_ONLY = ("play", "stop", "pause", "power on", "power off", "brake release", "load ")


def serve(sock: socket.socket, ctl: Controller) -> None:
    """Answer one dashboard client until it disconnects or says ``quit``."""
    sock.sendall((BANNER + "\n").encode())
    serve_lines(sock, lambda line: answer(ctl, line), last="quit")


def answer(ctl: Controller, line: str) -> str:
    """The dashboard's answer to one command line."""
    st = ctl.state
    cmd = line.strip()
    low = cmd.lower()
    with st.lock:
        if not st.remote_control and any(low.startswith(c) for c in _REMOTE_ONLY):
            return NOT_IN_REMOTE
        if low == "polyscopeversion":
            major, minor, bugfix, build = st.version
            return f"URSoftware {major}.{minor}.{bugfix}.{build} (Jul 19 2022)"
        if low == "get serial number":
            return st.serial_number
        if low == "get robot model":
            return st.robot_model_name
        if low == "is in remote control":
            return "true" if st.remote_control else "false"
        if low == "running":
            return f"Program running: {'true' if st.program_running else 'false'}"
        if low == "programstate":
            name = st.program_name if st.program_running else "<unnamed>"
            return f"{'PLAYING' if st.program_running else 'STOPPED'} {name}"
        if low == "robotmode":
            return f"Robotmode: {ROBOT_MODE_NAMES.get(st.robot_mode, 'RUNNING')}"
        if low == "safetymode":
            return f"Safetymode: {SAFETY_NAMES.get(st.safety_mode, 'NORMAL')}"
        if low == "safetystatus":
            return f"Safetystatus: {SAFETY_NAMES.get(st.safety_mode, 'NORMAL')}"
        if low == "stop":
            ctl.stop_program("dashboard stop")
            return "Stopped"
        if low == "play":
            return "Failed to execute: play"  # no .urp program can be loaded here
        if low == "pause":
            return "Failed to execute: pause"
        if low.startswith("load "):
            return f"File not found: {cmd[5:].strip()}"
        if low == "get loaded program":
            return "No program loaded"
        if low == "power on":
            if st.robot_mode == ROBOT_POWER_OFF and st.safety_mode == SAFETY_NORMAL:
                st.robot_mode = ROBOT_IDLE
            return "Powering on"
        if low == "power off":
            ctl.stop_program("power off")
            st.robot_mode = ROBOT_POWER_OFF
            return "Powering off"
        if low == "brake release":
            if st.robot_mode in (ROBOT_IDLE, ROBOT_POWER_OFF) and st.safety_mode == SAFETY_NORMAL:
                st.robot_mode = ROBOT_RUNNING
            return "Brake releasing"
        if low == "unlock protective stop":
            if st.safety_mode == SAFETY_PROTECTIVE_STOP:
                if ctl.robot_time - st.protective_stop_time < ctl.unlock_delay:
                    return UNLOCK_TOO_EARLY
                st.safety_mode = SAFETY_NORMAL
            return "Protective stop releasing"
        if low in ("close safety popup", "close popup"):
            return "closing safety popup" if "safety" in low else "closing popup"
        if low.startswith("popup"):
            return "showing popup"
        if low.startswith("addtolog"):
            return "Added log message"
        if low == "isprogramsaved":
            return "true <unnamed>"
        if low == "restart safety":
            return "Restarting safety"
        if low == "quit":
            return "Disconnected"
        if low == "shutdown":
            return "Shutting down"
    return f"could not understand: '{cmd}'"
