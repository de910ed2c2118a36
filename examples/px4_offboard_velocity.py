#!/usr/bin/env python3
"""Fly a PX4 vehicle with MAVSDK offboard velocity setpoints: arm, take off, fly, land.

A plain MAVSDK script written for PX4 SITL; it flies ``follow sim-vehicle`` unchanged.

    python examples/px4_offboard_velocity.py                       # udpin://127.0.0.1:14540
    python examples/px4_offboard_velocity.py --url udpin://127.0.0.1:14600
    MAVSDK_URL=udpin://127.0.0.1:14600 python examples/px4_offboard_velocity.py

Exit status 0 when the vehicle landed and disarmed.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, OffboardError, VelocityBodyYawspeed
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

DEFAULT_URL = "udpin://127.0.0.1:14540"


async def wait_for(stream, predicate, timeout_s: float):
    """First item of a telemetry stream that satisfies ``predicate``; closes the stream."""

    async def scan():
        async for item in stream:
            if predicate(item):
                return item
        return None

    try:
        return await asyncio.wait_for(scan(), timeout_s)
    finally:
        await stream.aclose()


async def fly(url: str, forward_m_s: float = 2.0, duration_s: float = 3.0) -> None:
    """Connect, arm, take off, fly forward in offboard, land and wait for disarm."""
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER))
    try:
        await mavsdk.add_any_connection(url)
        print(f"waiting for a PX4 autopilot on {url} ...")
        drone = await mavsdk.first_autopilot(timeout_s=20.0)
        if drone is None:
            raise RuntimeError(f"no autopilot found on {url}")
        action, offboard, telemetry = (
            ActionAsync(drone),
            OffboardAsync(drone),
            TelemetryAsync(drone),
        )

        print("waiting for global position and home ...")
        await wait_for(telemetry.subscribe_health_all_ok(), bool, 30.0)

        print("arming")
        await action.arm()
        print("taking off")
        await action.takeoff()
        await wait_for(telemetry.subscribe_in_air(), bool, 20.0)
        altitude = await action.get_takeoff_altitude()
        await wait_for(
            telemetry.subscribe_position(),
            lambda p: p.relative_altitude_m > 0.9 * altitude,
            30.0,
        )

        print("starting offboard")
        await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        try:
            await offboard.start()
        except OffboardError as error:
            await action.land()
            raise RuntimeError(f"offboard start failed: {error}") from error
        print(f"forward {forward_m_s} m/s for {duration_s} s")
        await offboard.set_velocity_body(VelocityBodyYawspeed(forward_m_s, 0.0, 0.0, 0.0))
        await asyncio.sleep(duration_s)
        await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        await asyncio.sleep(1.0)
        print("stopping offboard")
        await offboard.stop()

        print("landing")
        await action.land()
        await wait_for(telemetry.subscribe_in_air(), lambda in_air: not in_air, 60.0)
        await wait_for(telemetry.subscribe_armed(), lambda armed: not armed, 30.0)
        print("landed and disarmed")
        for plugin in (action, offboard, telemetry):
            plugin.destroy()
    finally:
        mavsdk.destroy()


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default=os.environ.get("MAVSDK_URL", DEFAULT_URL))
    parser.add_argument("--forward-m-s", type=float, default=2.0)
    parser.add_argument("--duration-s", type=float, default=3.0)
    args = parser.parse_args(argv)
    try:
        asyncio.run(fly(args.url, args.forward_m_s, args.duration_s))
    except (TimeoutError, RuntimeError) as error:
        print(f"failed: {error!r}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
