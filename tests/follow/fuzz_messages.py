"""Generated MQTT messages for fuzzing the command path (the test and bench/fuzz_commands.py).

A seeded generator, so a failing run can be replayed message by message. The mix:
near-schema JSON (the right fields with wrong types, extreme or non-finite numbers,
unicode, deep nesting, duplicate keys, huge arrays, extra fields), raw random bytes and
truncated JSON, on every command topic, on unknown ``cmd/`` topics and on topics beside
them (``state``, ``reply``, the wildcard levels); some published retained.
"""

from __future__ import annotations

import json
import random
from collections import Counter
from dataclasses import dataclass
from typing import Any

__all__ = ["FuzzMessage", "generate"]

COMMANDS = ("select", "cancel", "engage", "disengage", "set")
_ODD_TEXT = ["", " ", "é", "名前", "\u202e", "\x00", "🚁", "a" * 300, "null", "1e309", "-0"]
_ODD_NUMBERS = [0, -1, 1e308, -1e308, 2**63, -(2**63), 1e-320, 0.5, 1e6, 3.14]
_ODD_JSON_NUMBERS = ["NaN", "Infinity", "-Infinity", "1e400", "-0.0", "01", "1.", ".5"]


@dataclass(frozen=True)
class FuzzMessage:
    """One message to publish: topic, raw payload, retain flag, and its request id if it
    carries a readable one (a fresh id per message)."""

    topic: str
    payload: bytes
    retain: bool
    request_id: str | None


def _value(rng: random.Random, depth: int = 0) -> Any:
    kind = rng.randrange(9 if depth < 4 else 6)
    if kind == 0:
        return rng.choice(_ODD_NUMBERS)
    if kind == 1:
        return rng.choice(_ODD_TEXT)
    if kind == 2:
        return rng.choice([True, False, None])
    if kind == 3:
        return rng.uniform(-1e4, 1e4)
    if kind == 4:
        return [rng.uniform(-100, 2000) for _ in range(rng.choice([0, 1, 2, 3, 4, 5, 4000]))]
    if kind == 5:
        return rng.randrange(-10, 5000)
    if kind == 6:
        return [_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    if kind == 7:
        return {rng.choice(["x", "box_px", "v", "é"]): _value(rng, depth + 1)}
    nest: Any = 1
    for _ in range(rng.randrange(10, 200)):
        nest = [nest]
    return nest


def _near_schema(rng: random.Random, command: str, rid: str | None) -> bytes:
    body: dict[str, Any] = {}
    if rng.random() < 0.9:
        body["v"] = 1 if rng.random() < 0.8 else _value(rng)
    if rid is not None:
        body["request_id"] = rid
    fields = {
        "select": ["box_px", "box_norm", "point_px", "point_norm", "frame_ts"],
        "set": ["params"],
    }.get(command, [])
    for name in [*fields, "extra", "auth"]:
        if rng.random() < 0.4:
            body[name] = _value(rng)
    if command == "set" and rng.random() < 0.5:
        name = rng.choice(["follow_distance_m", "yaw.kp_per_s", "no.such", "A", "x" * 80])
        body["params"] = {name: _value(rng)}
    text = json.dumps(body, ensure_ascii=rng.random() < 0.5, allow_nan=True)
    roll = rng.random()
    if roll < 0.1 and text.endswith("}"):  # a duplicate key, as raw JSON allows
        text = text[:-1] + (', "v": "dup"}' if len(body) else '"v": 1}')
    elif roll < 0.2:
        text = text.replace("1", rng.choice(_ODD_JSON_NUMBERS), 1)
    elif roll < 0.25:
        text = text[: rng.randrange(max(1, len(text)))]  # truncated
    return text.encode("utf-8", errors="surrogatepass")


def generate(base: str, count: int, seed: int = 0) -> list[FuzzMessage]:
    """``count`` messages for the vehicle whose topics start with ``base`` (prefix/id)."""
    rng = random.Random(seed)
    out: list[FuzzMessage] = []
    for i in range(count):
        roll = rng.random()
        if roll < 0.75:
            command = rng.choice(COMMANDS)
        elif roll < 0.85:
            command = rng.choice(["warp", "select/extra", "", "SELECT", "cmd", "é", "x y"])
        else:
            command = ""
        topic = (
            f"{base}/cmd/{command}"
            if roll < 0.85
            else rng.choice(
                [
                    f"{base}/state",
                    f"{base}/reply",
                    f"{base}/cmdx",
                    f"{base}/cmd",
                    f"{base}/x/cmd/engage",
                ]
            )
        )
        rid = f"fz{i}" if rng.random() < 0.7 else None
        if rng.random() < 0.15:
            payload = bytes(rng.randrange(256) for _ in range(rng.choice([0, 1, 7, 64, 5000])))
            rid = None
        else:
            payload = _near_schema(rng, command, rid)
        retain = rng.random() < 0.03
        out.append(FuzzMessage(topic, payload, retain, rid))
    return out


def classify(messages: list[FuzzMessage], base: str) -> tuple[list[FuzzMessage], Counter[str]]:
    """Drop the messages that are valid state-changing commands (the fuzz judges that
    nothing else changes state); how many replies each readable request id must get (a
    mutation may have changed an id, so ids are read as the vehicle reads them)."""
    from follow.mqtt.commands import CommandError, EngageCommand, parse_command

    kept: list[FuzzMessage] = []
    expected: Counter[str] = Counter()
    head = f"{base}/cmd/"
    for m in messages:
        if not m.topic.startswith(head):
            kept.append(m)
            continue
        if m.retain and not m.payload:
            kept.append(m)
            continue
        result = parse_command(m.topic[len(head) :], m.payload, m.retain, 0.0)
        if not isinstance(result, (CommandError, EngageCommand)):
            continue  # a valid select, cancel, disengage or set: not part of the fuzz
        kept.append(m)
        answered = not isinstance(result, CommandError) or result.should_reply
        if result.request_id is not None and answered:
            expected[result.request_id] += 1
    return kept, expected
