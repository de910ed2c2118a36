"""Signed operator commands: HMAC-SHA256 over the topic, a timestamp, a nonce and the body.

With ``mqtt.command_key_file`` set, every command carries an ``auth`` object::

    {"v": 1, "request_id": "r1", ..., "auth": {"ts": 1765900000.25, "nonce": "9f2c...",
     "sig": "<64 hex digits>"}}

``sig`` is ``HMAC-SHA256(key, topic "\\n" ts "\\n" nonce "\\n" canonical body)``, where the
canonical body is the command's JSON without ``auth``, keys sorted, no spaces, UTF-8
(:func:`signed_message`), and ``ts`` is written as in the payload (a JSON number, Unix
seconds). A command is refused, with a reply that says which, when it is unsigned,
wrongly signed, older (or newer) than ``mqtt.command_max_age_s``, or carries a nonce
already seen within that window (a replay). The key never travels: both sides read it
from a file (docs/mqtt.md).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import os
import re
import secrets
from collections import OrderedDict
from pathlib import Path
from typing import Any

__all__ = [
    "AUTH_FIELD",
    "MIN_KEY_BYTES",
    "CommandVerifier",
    "KeyFileError",
    "read_key_file",
    "sign_body",
    "signed_message",
    "signed_when",
]

AUTH_FIELD = "auth"
MIN_KEY_BYTES = 32
_NONCE_RE = re.compile(r"^[A-Za-z0-9_\-]{16,64}$")
_SIG_RE = re.compile(r"^[0-9a-f]{64}$")


def signed_when(age_s: float) -> str:
    """A signature's time as an operator reads it: ``signed 121.3 s ago`` for a timestamp
    in the past (``age_s`` > 0), ``signed 12.0 s in the future`` for one ahead of this
    vehicle's clock."""
    if age_s >= 0.0:
        return f"signed {age_s:.1f} s ago"
    return f"signed {-age_s:.1f} s in the future"


class KeyFileError(ValueError):
    """The command key file is missing, unreadable or too short."""


def read_key_file(path: str | os.PathLike[str]) -> bytes:
    """The key: the file's bytes without surrounding whitespace, at least 32 of them."""
    p = Path(path).expanduser()
    try:
        key = p.read_bytes().strip()
    except OSError as exc:
        raise KeyFileError(f"{p}: cannot read the command key ({exc.strerror})") from exc
    if len(key) < MIN_KEY_BYTES:
        raise KeyFileError(
            f"{p}: the command key has {len(key)} bytes, at least {MIN_KEY_BYTES} are needed "
            "(make one with: head -c 32 /dev/urandom | xxd -p -c 64 > FILE)"
        )
    return key


def _canonical(body: dict[str, Any]) -> bytes:
    unsigned = {k: v for k, v in body.items() if k != AUTH_FIELD}
    text = json.dumps(unsigned, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return text.encode("utf-8")


def signed_message(topic: str, body: dict[str, Any], ts: float, nonce: str) -> bytes:
    """The bytes the signature covers."""
    return b"\n".join([topic.encode(), repr(float(ts)).encode(), nonce.encode(), _canonical(body)])


def sign_body(
    body: dict[str, Any], topic: str, key: bytes, now_s: float, nonce: str | None = None
) -> dict[str, Any]:
    """``body`` with its ``auth`` object for ``topic`` at ``now_s`` (Unix seconds)."""
    nonce = nonce or secrets.token_hex(16)
    ts = float(now_s)
    sig = hmac.new(key, signed_message(topic, body, ts, nonce), hashlib.sha256).hexdigest()
    unsigned = {k: v for k, v in body.items() if k != AUTH_FIELD}
    return {**unsigned, AUTH_FIELD: {"ts": ts, "nonce": nonce, "sig": sig}}


class CommandVerifier:
    """Checks signatures, age and replays; keeps the nonces of the last ``max_age_s``."""

    def __init__(self, key: bytes, max_age_s: float, max_nonces: int = 100_000) -> None:
        if len(key) < MIN_KEY_BYTES:
            raise KeyFileError(f"the command key needs at least {MIN_KEY_BYTES} bytes")
        self._key = key
        self.max_age_s = max_age_s
        self._max_nonces = max_nonces
        self._seen: OrderedDict[str, float] = OrderedDict()  # nonce -> receive time

    def check(self, topic: str, body: dict[str, Any], now_s: float) -> tuple[str, str] | None:
        """None when ``body`` is signed rightly and fresh, else ``(kind, reason)`` with
        kind ``unsigned``, ``bad_signature``, ``stale`` or ``replayed``."""
        auth = body.get(AUTH_FIELD)
        if auth is None:
            return "unsigned", "command not signed: this vehicle requires signed commands"
        if not isinstance(auth, dict) or set(auth) != {"ts", "nonce", "sig"}:
            return "unsigned", "auth must be an object with exactly ts, nonce and sig"
        ts, nonce, sig = auth["ts"], auth["nonce"], auth["sig"]
        if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not math.isfinite(ts):
            return "unsigned", "auth.ts must be a finite number (Unix seconds)"
        if not isinstance(nonce, str) or not _NONCE_RE.match(nonce):
            return "unsigned", "auth.nonce must be 16 to 64 letters, digits, '-' or '_'"
        if not isinstance(sig, str) or not _SIG_RE.match(sig):
            return "unsigned", "auth.sig must be 64 lowercase hex digits (HMAC-SHA256)"
        expected = hmac.new(
            self._key, signed_message(topic, body, float(ts), nonce), hashlib.sha256
        ).hexdigest()
        if not hmac.compare_digest(expected, sig):
            return "bad_signature", "signature does not match (wrong key, topic or payload)"
        age = now_s - float(ts)
        if abs(age) > self.max_age_s:
            return (
                "stale",
                f"{signed_when(age)}, outside command_max_age_s ({self.max_age_s:g} s)",
            )
        # Kept for twice the window: a timestamp may lie up to max_age_s in the future.
        self._forget_before(now_s - 2.0 * self.max_age_s)
        if nonce in self._seen:
            return "replayed", "nonce already used: a replayed command"
        self._seen[nonce] = now_s
        while len(self._seen) > self._max_nonces:
            self._seen.popitem(last=False)
        return None

    def _forget_before(self, t_s: float) -> None:
        while self._seen:
            nonce, seen_s = next(iter(self._seen.items()))
            if seen_s >= t_s:
                break
            del self._seen[nonce]
