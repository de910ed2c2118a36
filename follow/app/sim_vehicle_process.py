"""The sim vehicle as a child process (``follow sim-vehicle``), like a SITL autopilot.

Running it apart keeps its physics and MAVLink threads off this process's interpreter
lock, so the control loop keeps time; the app then sees it only through MAVLink over UDP,
exactly as it sees PX4 SITL.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
from pathlib import Path

__all__ = ["SimVehicleProcess"]

_log = logging.getLogger(__name__)
_REPO_ROOT = Path(__file__).resolve().parents[2]


class SimVehicleProcess:
    """Starts ``follow sim-vehicle`` on enter and stops it (SIGTERM, then SIGKILL) on exit."""

    def __init__(
        self,
        scenario: Path,
        api_port: int,
        gcs_port: int | None = None,
        setpoint_log: Path | None = None,
        command_log: Path | None = None,
        rc_present: bool = False,
        params: dict[str, float] | None = None,
        autopilot: str = "px4",
    ) -> None:
        self.args = [
            sys.executable, "-m", "follow", "sim-vehicle",
            "--autopilot", autopilot,
            "--scenario", str(scenario),
            "--api-port", str(api_port),
            "--gcs-port", str(gcs_port or 0),
            # Killed, this process leaves no orphan: the vehicle flies on 30 s (its
            # offboard-loss failsafe acts, as a real autopilot's does), then stops.
            "--exit-with-parent", str(os.getpid()),
        ]  # fmt: skip
        if setpoint_log is not None:
            self.args += ["--setpoint-log", str(setpoint_log)]
        if command_log is not None:
            self.args += ["--command-log", str(command_log)]
        if rc_present:
            self.args.append("--rc")
        for name, value in sorted((params or {}).items()):
            self.args += ["--param", f"{name}={value:g}"]
        self.proc: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> SimVehicleProcess:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(_REPO_ROOT), env.get("PYTHONPATH")]))
        # Its own session: a Ctrl-C in the terminal reaches the app alone, which lands the
        # vehicle and then stops it, in that order.
        self.proc = subprocess.Popen(
            self.args, env=env, stdin=subprocess.DEVNULL, start_new_session=True
        )
        _log.info("sim vehicle started as process %d", self.proc.pid)
        return self

    @property
    def pid(self) -> int | None:
        """The child's process id (None before it started)."""
        return self.proc.pid if self.proc is not None else None

    def restart(self) -> None:
        """Kill the child (a crashed SITL) and start a fresh one on the same ports: it
        comes back disarmed on the ground, as a rebooted autopilot does."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5.0)
        self.__enter__()

    def __exit__(self, *exc: object) -> None:
        proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            _log.warning("sim vehicle did not stop on SIGTERM; killing it")
            proc.kill()
            proc.wait(timeout=5.0)

    @property
    def alive(self) -> bool:
        """Whether the child still runs."""
        return self.proc is not None and self.proc.poll() is None
