"""Opening the run's outer parts, each onto the run's exit stack: the sim vehicle, the
recorder, and the operator's links (the ground station's camera, MQTT, the page).

Each function takes the config and the few parts it connects, and returns what it opened;
the exit stack closes them in reverse order.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from follow.app.adapters import AppView, GcsAdapter
from follow.commands.handler import CommandHandler
from follow.config import AppConfig

__all__ = ["open_operator_links", "open_recorder", "open_sim_vehicle"]


def open_sim_vehicle(
    cfg: AppConfig, scenario: Any, stack: contextlib.AsyncExitStack
) -> tuple[Any, Any]:
    """The sim vehicle where the config runs one: ``(in-process vehicle, child process)``,
    one of them or neither (a SITL or a real vehicle)."""
    sim = cfg.sim
    if sim.run_vehicle and sim.vehicle_in_process:
        from sim.autopilot import AutopilotConfig, SimVehicle

        vehicle = SimVehicle.from_scenario(
            scenario,
            params=dict(sim.vehicle_params),
            api_port=sim.api_port,
            gcs_port=sim.gcs_port,
            setpoint_log_path=sim.vehicle_setpoint_log,
            command_log_path=sim.vehicle_command_log,
            config=AutopilotConfig(
                rc_present=sim.vehicle_rc_present, autopilot=sim.vehicle_autopilot
            ),
        )
        return stack.enter_context(vehicle), None
    if sim.run_vehicle:
        from follow.app.sim_vehicle_process import SimVehicleProcess

        process = SimVehicleProcess(
            sim.scenario,
            sim.api_port,
            sim.gcs_port,
            sim.vehicle_setpoint_log,
            sim.vehicle_command_log,
            sim.vehicle_rc_present,
            dict(sim.vehicle_params),
            autopilot=sim.vehicle_autopilot,
        )
        return None, stack.enter_context(process)
    return None, None


def open_recorder(
    config: AppConfig,
    out_dir: Path | None,
    clock: Callable[[], float],
    stack: contextlib.ExitStack | contextlib.AsyncExitStack,
) -> Any:
    """The flight recorder (``recorder.enabled``), under ``out_dir/recordings`` when the run
    has an output folder; None when recording is off."""
    cfg = config.recorder
    if not cfg.enabled:
        return None
    from follow.app.recording_bridge import recorder_config_from_app
    from follow.recording import Recorder

    root = out_dir / "recordings" if out_dir else cfg.out_dir
    weights = getattr(config.tracker, "weights", None)
    if config.tracker.type == "siamapn":
        from tracker.weights import resolve_weights

        weights = resolve_weights(weights)  # unset: the shipped file; random: none
    recorder = Recorder(
        recorder_config_from_app(config),
        root,
        config_snapshot=config,
        weights_path=weights,
        clock=clock,
    )
    stack.callback(recorder.close)
    return recorder


async def open_operator_links(
    cfg: AppConfig,
    commands: CommandHandler,
    view: AppView,
    event_loop: Callable[[], asyncio.AbstractEventLoop | None],
    on_broker_change: Callable[[bool], None],
    stack: contextlib.AsyncExitStack,
) -> tuple[Any, Any]:
    """The ground station's camera link, the MQTT link and the operator page, as
    configured; ``(mqtt, page)`` (None where off). Every command they carry goes to
    ``commands``."""
    mqtt: Any = None
    page: Any = None
    if cfg.gcs_camera.enabled:
        from follow.gcs.camera import GcsCameraLink

        gcs = GcsAdapter(commands, view, event_loop)
        stack.enter_context(
            GcsCameraLink(
                cfg.gcs_camera,
                on_select=gcs.on_select,
                on_cancel=gcs.on_cancel,
                status=gcs.status,
                image_size_px=view.frame_size,
            )
        )
    if cfg.mqtt.enabled:
        from follow.mqtt import MqttLink

        mqtt = MqttLink.from_config(
            cfg.mqtt,
            cfg.vehicle_id,
            validate_set=view.validate_set,
            on_connection_change=on_broker_change,
            frame_size_px=view.frame_size,
        )
        await stack.enter_async_context(mqtt)
    if cfg.ui.enabled:
        from follow.operator_ui import OperatorServer

        page = OperatorServer(
            cfg.ui,
            view,
            commands,
            vehicle_id=cfg.vehicle_id,
            stale_command_s=cfg.mqtt.stale_command_s,
        )
        await stack.enter_async_context(page)
    return mqtt, page
