"""Helpers for the app's closed-loop tests: the real sim vehicle, the real MAVSDK core
and (where asked) a real mosquitto, each on its own free port."""

from __future__ import annotations

import asyncio
import contextlib
import faulthandler
import itertools
import json
import socket
import sys
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from follow.app.runtime import AppOptions, FollowApp
from follow.config import AppConfig, load_config
from follow.core.types import FollowState
from sim.autopilot import CommandRecord, SetpointRecord, read_command_log, read_setpoint_log

REPO_ROOT = Path(__file__).resolve().parents[2]


def scenario_path(name: str) -> str:
    """Absolute path of a shipped scenario file."""
    return str(REPO_ROOT / "configs" / "scenarios" / f"{name}.yaml")


def free_udp_port() -> int:
    """A UDP port nobody on 127.0.0.1 uses right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def app_config(
    *overrides: str,
    setpoint_log: Path | None = None,
    command_log: Path | None = None,
    mqtt_port: int | None = None,
    tracker: str = "oracle",
) -> AppConfig:
    """The default sim config on a private MAVLink port (and broker), plus overrides.

    ``tracker``: ``"oracle"`` (the sim's truth, the default here: these tests judge the
    app, not the tracker) or ``"config"`` (the tracker of configs/sim.yaml).

    The sim vehicle runs as its own process, as a SITL would; with ``setpoint_log`` it
    writes every setpoint it receives there (read with ``vehicle_setpoints``).
    """
    port = free_udp_port()
    base = [
        f"sim.api_port={port}",
        f"flight.url=udpin://127.0.0.1:{port}",
        "flight.land_on_exit=false",
        "recorder.enabled=false",
    ]
    if tracker == "oracle":
        base.append("tracker.type=oracle")
    elif tracker != "config":
        raise ValueError(f"tracker must be 'oracle' or 'config', got {tracker!r}")
    if setpoint_log is not None:
        base.append(f"sim.vehicle_setpoint_log={setpoint_log}")
    if command_log is not None:
        base.append(f"sim.vehicle_command_log={command_log}")
    if mqtt_port is not None:
        base += ["mqtt.enabled=true", "mqtt.host=127.0.0.1", f"mqtt.port={mqtt_port}"]
    return load_config(None, [*base, *overrides])


@contextlib.asynccontextmanager
async def running_app(
    config: AppConfig, options: AppOptions | None = None, ready_timeout_s: float = 90.0
) -> AsyncIterator[tuple[FollowApp, asyncio.Task[dict[str, Any]]]]:
    """Start ``FollowApp.run`` in a task; yield once it flies; stop it safely at the end."""
    app = FollowApp(config, options or AppOptions(install_signal_handlers=False))
    task = asyncio.create_task(app.run())
    ready = asyncio.create_task(app.ready.wait())
    done, _ = await asyncio.wait({task, ready}, timeout=ready_timeout_s,
                                 return_when=asyncio.FIRST_COMPLETED)  # fmt: skip
    if task in done:
        ready.cancel()
        task.result()  # raises what went wrong
        raise AssertionError("the app ended before it was ready")
    if ready not in done:
        ready.cancel()
        app.request_stop("test: not ready in time")
        await asyncio.wait_for(task, 60.0)
        raise AssertionError(f"the app was not ready in {ready_timeout_s} s")
    try:
        yield app, task
    finally:
        app.request_stop("test finished")
        try:
            await asyncio.wait_for(asyncio.shield(task), 90.0)
        except TimeoutError:
            _dump_stuck_shutdown(task)
            raise


def _dump_stuck_shutdown(task: asyncio.Task[Any]) -> None:
    """An app that did not stop in time: print every thread's stack and every task's."""
    print("the app did not stop within 90 s; threads:", file=sys.stderr)
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    for other in asyncio.all_tasks():
        print(f"task {other.get_name()}:", file=sys.stderr)
        other.print_stack(limit=8, file=sys.stderr)


async def wait_until(
    predicate: Callable[[], bool],
    timeout_s: float,
    what: str,
    poll_s: float = 0.02,
    context: Callable[[], str] | None = None,
) -> float:
    """Wait for ``predicate``; the monotonic time it became true. On a timeout the error
    names ``what`` and, if given, ``context()`` (what the app was doing)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            seen = f"; {context()}" if context is not None else ""
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}{seen}")
        await asyncio.sleep(poll_s)
    return time.monotonic()


async def wait_for_state(app: FollowApp, state: FollowState, timeout_s: float) -> float:
    """Wait for the follow state; the transition time on the app's clock."""
    await wait_until(lambda: app.state == state, timeout_s, f"state {state.value}")
    times = [tr.t_s for tr in app.supervisor.transitions if tr.to_state == state]
    return times[-1]


def app_context(app: FollowApp) -> str:
    """The app's state, the vehicle's mode and the last transitions, for a failure message."""
    assert app.link is not None
    recent = "; ".join(
        f"{tr.t_s:.2f} {tr.to_state.value}: {tr.reason}" for tr in app.supervisor.transitions[-5:]
    )
    return (
        f"state {app.state.value}, vehicle in {app.link.telemetry().flight_mode.value}, "
        f"transitions: {recent}"
    )


def transition_times(app: FollowApp, state: FollowState) -> list[float]:
    """Every time the app entered ``state``."""
    return [tr.t_s for tr in app.supervisor.transitions if tr.to_state == state]


def visible_truth_box(app: FollowApp) -> tuple[Any, tuple[float, float, float, float]] | None:
    """The newest frame and the target's true box in it (the operator's eyes)."""
    frame = app.pump.latest if app.pump else None
    if frame is None:
        return None
    truth = app.source.truth_for(frame.index)  # type: ignore[union-attr]
    if truth is None or truth.box_xywh_px is None or truth.visible_fraction < 0.8:
        return None
    return frame, truth.box_xywh_px


def vehicle_setpoints(config: AppConfig) -> list[SetpointRecord]:
    """Every setpoint the sim vehicle received so far (its own log)."""
    path = config.sim.vehicle_setpoint_log
    assert path is not None, "app_config(setpoint_log=...) was not given"
    return read_setpoint_log(path) if Path(path).exists() else []


def command_payload(request_id: str, **fields: Any) -> bytes:
    """A versioned command body."""
    return json.dumps({"v": 1, "request_id": request_id, **fields}).encode()


def vehicle_commands(config: AppConfig) -> list[CommandRecord]:
    """Every command the sim vehicle received so far (its own log)."""
    path = config.sim.vehicle_command_log
    assert path is not None, "app_config(command_log=...) was not given"
    return read_command_log(path) if Path(path).exists() else []


def new_values(records: list[SetpointRecord]) -> list[SetpointRecord]:
    """The setpoints whose value differs from the one before: what only the app produces.

    MAVSDK resends the last setpoint by itself at about 20 Hz, bit for bit; a stream of
    new values at the configured rate can only come from the app's control loop.
    """
    out: list[SetpointRecord] = []
    previous: tuple[float, ...] | None = None
    for r in records:
        value = (r.vx, r.vy, r.vz, r.yaw_rate_rad_s)
        if value != previous:
            out.append(r)
        previous = value
    return out


def rate_and_largest_gap(times_s: list[float]) -> tuple[float, float]:
    """(events per second, largest gap in ms) of sorted event times."""
    if len(times_s) < 2:
        return 0.0, float("inf")
    span = times_s[-1] - times_s[0]
    gaps = [b - a for a, b in itertools.pairwise(times_s)]
    return (len(times_s) - 1) / span, max(gaps) * 1000.0
