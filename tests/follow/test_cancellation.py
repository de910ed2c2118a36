"""A cancellation a library swallowed (as Python 3.11's asyncio.wait_for can) still ends
the app's loops, so that a shutdown never waits for ever."""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import pytest

from follow.commands.handler import command_loop
from follow.core.cancellation import raise_if_cancel_requested


async def _swallowing_sleep(seconds: float) -> None:
    """A library call that loses a cancellation that arrives while it waits."""
    with contextlib.suppress(asyncio.CancelledError):
        await asyncio.sleep(seconds)


def test_raises_after_a_swallowed_cancel_and_not_otherwise() -> None:
    async def body() -> str:
        await _swallowing_sleep(5.0)
        raise_if_cancel_requested()
        return "carried on"

    async def scenario() -> tuple[str, bool]:
        quiet = await asyncio.create_task(body_without_cancel())
        task = asyncio.create_task(body())
        await asyncio.sleep(0.01)
        task.cancel()
        try:
            await task
        except asyncio.CancelledError:
            return quiet, True
        return quiet, False

    async def body_without_cancel() -> str:
        await _swallowing_sleep(0.01)
        raise_if_cancel_requested()
        return "carried on"

    quiet, cancelled = asyncio.run(scenario())
    assert quiet == "carried on"
    assert cancelled


class _Mqtt:
    """Commands keep coming; each reply loses the cancellation, as aiomqtt's can."""

    async def next_command(self, timeout_s: float | None = None) -> Any:
        await asyncio.sleep(0.001)
        return object()

    async def accept(self, command: Any) -> bool:
        await _swallowing_sleep(0.05)
        return True

    async def reject(self, command: Any, reason: str) -> bool:
        return await self.accept(command)


class _Handler:
    async def apply(self, command: Any, source: str) -> tuple[bool, str]:
        return True, ""


@pytest.mark.timeout(20)  # without the fix the loop never ends: this times out
def test_command_loop_ends_when_its_cancel_is_swallowed_in_a_reply() -> None:
    async def scenario() -> None:
        task = asyncio.create_task(command_loop(_Handler(), _Mqtt()))  # type: ignore[arg-type]
        await asyncio.sleep(0.12)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await asyncio.wait_for(asyncio.shield(task), 2.0)

    asyncio.run(scenario())
