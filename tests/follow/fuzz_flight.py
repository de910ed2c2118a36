"""One fuzz run: a following sim flight, a real broker, N generated messages.

Used by tests/follow/test_mqtt_fuzz.py (about 1,000 messages) and bench/fuzz_commands.py
(10,000 and more).
"""

from __future__ import annotations

import asyncio
import json
import resource
import time
from collections import Counter
from typing import Any

import aiomqtt

from follow.core.types import FollowState
from tests.follow.app_harness import app_config, running_app, wait_until
from tests.follow.fuzz_messages import classify, generate


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 2**20


async def fuzz_flight(broker_port: int, count: int, seed: int = 0) -> dict[str, Any]:
    """Fly, publish ``count`` fuzz messages while FOLLOWING, and return the figures."""
    config = app_config(mqtt_port=broker_port)
    base = f"{config.mqtt.prefix}/{config.vehicle_id}"
    # Generate a margin: the valid state-changing commands (about 6 %) are left out.
    messages, _ = classify(generate(base, int(count * 1.15) + 20, seed), base)
    messages, expected = classify(messages[:count], base)
    replies: Counter[str] = Counter()
    async with running_app(config) as (app, _task):
        await wait_until(lambda: app.state == FollowState.FOLLOWING, 60.0, "FOLLOWING")
        await asyncio.sleep(1.0)
        transitions_before = len(app.supervisor.transitions)
        rss_start = _rss_mb()
        async with aiomqtt.Client("127.0.0.1", broker_port) as client:
            await client.subscribe(f"{base}/reply", qos=1)

            async def listen() -> None:
                async for message in client.messages:
                    try:
                        body = json.loads(bytes(message.payload))  # type: ignore[arg-type]
                    except ValueError:
                        continue
                    if not isinstance(body, dict) or "status" not in body:
                        continue  # a fuzz message published on the reply topic itself
                    rid = body.get("request_id")
                    if isinstance(rid, str):
                        replies[rid] += 1

            listener = asyncio.create_task(listen())
            t0 = app.clock()
            sent_before = app.metrics.setpoints_sent
            for i, m in enumerate(messages):
                await client.publish(m.topic, m.payload, qos=1 if i % 3 else 0, retain=m.retain)
                if i % 200 == 199:
                    await asyncio.sleep(0.05)
            deadline = time.monotonic() + 30.0
            while sum(replies.values()) < expected.total() and time.monotonic() < deadline:
                await asyncio.sleep(0.1)
            await asyncio.sleep(1.0)  # late duplicates would arrive now
            t1 = app.clock()
            listener.cancel()
            for m in messages:  # clear what the fuzz left retained on the broker
                if m.retain:
                    await client.publish(m.topic, b"", qos=1, retain=True)
        rss_end = _rss_mb()
        state = app.state
        new_transitions = app.supervisor.transitions[transitions_before:]
        sent = app.metrics.setpoints_sent - sent_before
        largest_gap_ms = (app.metrics.largest_setpoint_gap_s or 0.0) * 1000.0
        alive = not _task.done()
    return {
        "messages": len(messages),
        "with_request_id": expected.total(),
        "replies_missing": (expected - replies).total(),
        "replies_extra": (replies - expected).total(),
        "replies_extra_ids": sorted(replies - expected)[:5],
        "state": state.value,
        "state_changes": [
            f"{t.from_state.value}->{t.to_state.value}: {t.reason}" for t in new_transitions
        ],
        "app_alive": alive,
        "fuzz_s": round(t1 - t0, 2),
        "setpoint_rate_hz": round(sent / (t1 - t0), 2) if t1 > t0 else None,
        "setpoint_largest_gap_ms": round(largest_gap_ms, 1),
        "rss_start_mb": round(rss_start, 1),
        "rss_end_mb": round(rss_end, 1),
        "rss_growth_pct": round(100.0 * (rss_end - rss_start) / rss_start, 2),
    }
