"""Helpers for tests that fly the sim vehicle with the real MAVSDK core."""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import AsyncIterator, Callable
from typing import Any, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

T = TypeVar("T")


def free_udp_port() -> int:
    """A UDP port on loopback that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


async def first_matching(
    stream: AsyncIterator[T], predicate: Callable[[T], bool], timeout_s: float
) -> T:
    """The first item of a MAVSDK subscription that satisfies ``predicate``.

    Raises TimeoutError; always closes the subscription.
    """

    async def scan() -> T:
        async for item in stream:
            if predicate(item):
                return item
        raise AssertionError("subscription ended")

    try:
        return await asyncio.wait_for(scan(), timeout_s)
    finally:
        await stream.aclose()  # type: ignore[attr-defined]


async def wait_until(condition: Callable[[], bool], timeout_s: float, poll_s: float = 0.02) -> bool:
    """Poll a condition without blocking the event loop; False on timeout."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(poll_s)
    return True


class MavsdkSession:
    """One MAVSDK instance connected to one autopilot, with the plugins the tests use."""

    def __init__(self, mavsdk: Mavsdk, system: Any, connect_s: float) -> None:
        self.mavsdk = mavsdk
        self.system = system
        self.connect_s = connect_s
        self.action = ActionAsync(system)
        self.offboard = OffboardAsync(system)
        self.telemetry = TelemetryAsync(system)
        self.param = ParamAsync(system)

    @classmethod
    async def connect(cls, port: int, timeout_s: float = 10.0) -> MavsdkSession:
        """Listen on ``udpin://127.0.0.1:port`` as PX4 SITL clients do and find the autopilot."""
        config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        mavsdk = Mavsdk(config)
        t0 = time.monotonic()
        try:
            await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await mavsdk.first_autopilot(timeout_s=timeout_s)
        except BaseException:
            mavsdk.destroy()
            raise
        if system is None:
            mavsdk.destroy()
            raise TimeoutError(f"no autopilot on udpin://127.0.0.1:{port} in {timeout_s} s")
        return cls(mavsdk, system, time.monotonic() - t0)

    def destroy(self) -> None:
        """Release the plugins and the MAVSDK instance (MAVSDK stops sending at once)."""
        for plugin in (self.action, self.offboard, self.telemetry, self.param):
            plugin.destroy()
        self.mavsdk.destroy()
