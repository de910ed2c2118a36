"""Fuzzing the command path while FOLLOWING: about 1,000 generated messages through a
real mosquitto (bench/fuzz_commands.py runs 10,000 and more)."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from tests.follow.fuzz_flight import fuzz_flight
from tests.follow.fuzz_messages import classify, generate

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_generated_messages_cover_the_mix() -> None:
    msgs = generate("sf/d1", 2000, seed=1)
    kept, expected = classify(msgs, "sf/d1")
    assert len(kept) > 1800 and expected.total() > 600
    assert any(not m.topic.startswith("sf/d1/cmd/") for m in kept)  # topics beside them
    assert any(m.retain for m in kept)
    assert any(len(m.payload) > 4096 for m in kept)  # oversized
    assert any(b"[[[[[[[[[[" in m.payload for m in kept)  # deep nesting


def test_fuzzing_the_command_path_while_following(mosquitto: Any) -> None:
    out = asyncio.run(fuzz_flight(mosquitto.port, 1000, seed=7))
    assert out["app_alive"] and out["state"] == "FOLLOWING", out
    assert out["state_changes"] == [], out["state_changes"]
    assert out["replies_missing"] == 0 and out["replies_extra"] == 0, out
    assert out["setpoint_rate_hz"] >= 0.9 * 30.0, out
    assert out["rss_growth_pct"] <= 5.0, out
