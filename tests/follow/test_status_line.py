"""The live status: a redrawn line on a terminal, plain 1 Hz log lines elsewhere."""

from __future__ import annotations

import asyncio
import io
import logging
from typing import Any

import pytest

from follow.app.publishing import status_loop
from follow.config import load_config
from follow.core.types import FollowState, Frame
from follow.pipeline.step import FollowStep


class _View:
    step = FollowStep(load_config(None))
    state = FollowState.TRACKING

    def world_time_s(self) -> float:
        return 1.5

    def state_dict(self) -> dict[str, Any]:
        return {
            "state": "TRACKING",
            "range_m": None,
            "score": 0.9,
            "tracker_fps": 20.0,
            "command": {"forward_m_s": 0.0, "yaw_rate_deg_s": 0.0},
            "telemetry": {"flight_mode": "HOLD", "height_m": 10.0},
        }

    def latest_frame(self) -> Frame | None:
        return None


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


async def _run_for(seconds: float, stream: io.StringIO, log_midway: bool = False) -> None:
    task = asyncio.create_task(status_loop(_View(), stream))
    await asyncio.sleep(seconds / 2)
    if log_midway:
        logging.getLogger("follow.test").warning("a log line")
    await asyncio.sleep(seconds / 2)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task


def test_to_a_pipe_the_status_is_logged_at_1_hz_without_carriage_returns(caplog) -> None:
    caplog.set_level(logging.INFO, logger="follow.app.publishing")
    pipe = io.StringIO()
    asyncio.run(_run_for(2.3, pipe))
    assert pipe.getvalue() == ""
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("status ")]
    assert len(lines) == 2 and "TRACKING" in lines[0] and "\r" not in "".join(lines)


def test_on_a_terminal_log_lines_clear_the_status_line_first() -> None:
    terminal = _Terminal()
    root = logging.getLogger()
    handler = logging.StreamHandler(terminal)
    root.addHandler(handler)
    try:
        asyncio.run(_run_for(1.6, terminal, log_midway=True))
    finally:
        root.removeHandler(handler)
    text = terminal.getvalue()
    assert text.count("\r[") >= 2 and "TRACKING" in text
    assert "\r\x1b[Ka log line\n" in text  # the status line is cleared before the log line
    assert not handler.filters  # the clearing filter is gone once the loop ends
