"""The operator page, served by the app in its own event loop (aiohttp).

Routes (docs/operator.md):

- ``GET /``: the page (``?token=...`` once sets the token cookie, then redirects to ``/``);
- ``GET /static/<file>``: its script and style sheet, from this package;
- ``GET /ws``: a WebSocket with the state (text, 2 Hz), and each live frame as a text
  header (``frame_ts``, size, sequence number) followed by the annotated JPEG (binary);
- ``GET /api/state``: the state once, as JSON;
- ``POST /api/cmd/<command>``: ``select``, ``cancel``, ``engage``, ``disengage``, ``hold``,
  ``set``, with the MQTT command's JSON body; parsed by ``follow.mqtt.parse_command`` and
  run by the app's ``CommandHandler`` (the MQTT path's own), answered with the MQTT reply;
- ``POST /api/control``: ``{"take": true}`` or ``{"take": false}``.

Every request passes the Host check, the token (when configured), the Origin check for
anything that is not a plain read, and the body size bound. Only the session that holds
control (``follow.operator_ui.access.ControlLease``) may command.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import secrets
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any, Protocol

from aiohttp import WSMsgType, web

from follow.commands.handler import CommandHandler
from follow.config.ui import UiConfig
from follow.core.frame_time import frame_ts_of
from follow.core.types import Frame
from follow.mqtt.commands import CommandError, CommandErrorKind, SetCommand, parse_command
from follow.mqtt.payloads import reply_payload, to_json_safe
from follow.operator_ui.access import (
    AccessPolicy,
    ControlLease,
    OperatorUiError,
    read_token_file,
)
from follow.operator_ui.params import ParamInput

__all__ = ["OperatorServer", "PageView"]

_log = logging.getLogger(__name__)

TOKEN_COOKIE = "sf_token"
SESSION_COOKIE = "sf_session"
_STATE_PERIOD_S = 0.5
_SEND_TIMEOUT_S = 2.0
_STATIC_FILES = {
    "page.js": "application/javascript",
    "page.css": "text/css",
}
_CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
)


class PageView(Protocol):
    """What the page shows of the app (``FollowApp`` provides it)."""

    def state_dict(self) -> dict[str, Any]: ...

    def latest_frame(self) -> Frame | None: ...

    def frame_jpeg(self, frame: Frame, width_px: int, jpeg_quality: int) -> bytes | None: ...

    def param_inputs(self) -> list[ParamInput]: ...

    def validate_set(self, params: dict[str, Any]) -> str | None: ...


@dataclass
class _FramePacket:
    seq: int
    header: str
    jpeg: bytes


def _json_response(body: dict[str, Any], status: int = 200) -> web.Response:
    return web.Response(
        text=json.dumps(to_json_safe(body)), status=status, content_type="application/json"
    )


def _refusal(status: int, reason: str, error: str) -> web.Response:
    return _json_response({"status": "rejected", "reason": reason, "error": error}, status)


def _not_json(request: web.Request) -> web.Response | None:
    """The 415 refusal of a body that is not declared JSON, or None."""
    if request.content_type == "application/json":
        return None
    return _refusal(
        415, f"content type must be application/json, got {request.content_type}",
        "bad_content_type",
    )  # fmt: skip


class OperatorServer:
    """The page's web server; ``async with`` starts and stops it."""

    def __init__(
        self,
        config: UiConfig,
        view: PageView,
        handler: CommandHandler,
        *,
        vehicle_id: str = "",
        stale_command_s: float = 2.0,
        wall_clock_s: Callable[[], float] = time.time,
    ) -> None:
        self.config = config
        self._view = view
        self._vehicle_id = vehicle_id
        self._handler = handler
        self._stale_command_s = stale_command_s
        self._wall_clock_s = wall_clock_s
        token = read_token_file(config.token_file) if config.token_file is not None else None
        self.policy = AccessPolicy(config.host, token, tuple(config.allowed_hosts))
        self.lease = ControlLease(config.control_idle_s)
        self._runner: web.AppRunner | None = None
        self._encoder: asyncio.Task[None] | None = None
        self._packet: _FramePacket | None = None
        self._sockets: set[web.WebSocketResponse] = set()
        self.url = f"http://{config.host}:{config.port}/"

    # ---- lifecycle -------------------------------------------------------------

    async def __aenter__(self) -> OperatorServer:
        app = web.Application(
            client_max_size=self.config.max_request_bytes, middlewares=[self._guard]
        )
        app.router.add_get("/", self._index)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/api/state", self._state)
        app.router.add_post("/api/cmd/{command}", self._command)
        app.router.add_post("/api/control", self._control)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.config.host, self.config.port)
        try:
            await site.start()
        except OSError as exc:
            await self._runner.cleanup()
            raise OperatorUiError(
                f"ui.port: cannot serve the operator page on {self.config.host}:"
                f"{self.config.port}: {exc.strerror or exc}"
            ) from exc
        self._encoder = asyncio.create_task(self._encode_frames(), name="ui-frames")
        _log.info(
            "operator page on %s%s", self.url, " (token required)" if self.policy.token else ""
        )
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._encoder is not None:
            self._encoder.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._encoder
        for ws in list(self._sockets):
            with contextlib.suppress(Exception):
                await ws.close()
        if self._runner is not None:
            await self._runner.cleanup()

    # ---- the guard on every request ----------------------------------------------

    @web.middleware
    async def _guard(
        self, request: web.Request, handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
    ) -> web.StreamResponse:
        response = await self._checked(request, handler)
        response.headers.setdefault("Content-Security-Policy", _CSP)
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Referrer-Policy", "no-referrer")
        response.headers.setdefault("Cache-Control", "no-store")
        return response

    async def _checked(
        self, request: web.Request, handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
    ) -> web.StreamResponse:
        host = request.headers.get("Host")
        reason = self.policy.check_host(host)
        if reason is not None:
            return _refusal(421, reason, "bad_host")
        writes = request.method not in ("GET", "HEAD") or request.path == "/ws"
        if writes:
            reason = self.policy.check_origin(
                request.headers.get("Origin"), host, request.headers.get("Sec-Fetch-Site")
            )
            if reason is not None:
                _log.warning("operator page: %s from %s", reason, request.remote)
                return _refusal(403, reason, "cross_origin")
        if request.path == "/" and "token" in request.query:
            return self._token_login(request)
        reason = self.policy.check_token(self._presented_token(request))
        if reason is not None:
            _log.warning("operator page: %s (%s %s from %s)", reason, request.method,
                         request.path, request.remote)  # fmt: skip
            return _refusal(401, reason, "no_token" if "required" in reason else "bad_token")
        if request.content_length is not None and (
            request.content_length > self.config.max_request_bytes
        ):
            return _refusal(
                413,
                f"request body of {request.content_length} bytes is over the "
                f"{self.config.max_request_bytes}-byte bound (ui.max_request_bytes)",
                "oversized",
            )
        try:
            return await handler(request)
        except web.HTTPRequestEntityTooLarge:
            return _refusal(
                413,
                f"request body over the {self.config.max_request_bytes}-byte bound "
                "(ui.max_request_bytes)",
                "oversized",
            )

    def _presented_token(self, request: web.Request) -> str | None:
        auth = request.headers.get("Authorization", "")
        if auth.startswith("Bearer "):
            return auth[len("Bearer ") :].strip()
        return request.cookies.get(TOKEN_COOKIE)

    def _token_login(self, request: web.Request) -> web.StreamResponse:
        reason = self.policy.check_token(request.query.get("token"))
        if reason is not None:
            _log.warning("operator page: %s (login from %s)", reason, request.remote)
            return _refusal(401, reason, "bad_token")
        response = web.Response(status=303, headers={"Location": "/"})
        response.set_cookie(
            TOKEN_COOKIE, request.query["token"], httponly=True, samesite="Strict", path="/"
        )
        return response

    # ---- the page ----------------------------------------------------------------

    async def _index(self, request: web.Request) -> web.StreamResponse:
        page = resources.files("follow.operator_ui").joinpath("static/index.html").read_text()
        response = web.Response(text=page, content_type="text/html")
        if SESSION_COOKIE not in request.cookies:
            response.set_cookie(
                SESSION_COOKIE, secrets.token_hex(16), httponly=True, samesite="Strict", path="/"
            )
        return response

    async def _static(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        if name not in _STATIC_FILES:
            raise web.HTTPNotFound()
        data = resources.files("follow.operator_ui").joinpath(f"static/{name}").read_bytes()
        return web.Response(body=data, content_type=_STATIC_FILES[name])

    def _page_state(self, session: str | None) -> dict[str, Any]:
        holder = self.lease.holder
        return {
            "type": "state",
            "vehicle_id": self._vehicle_id,
            "state": self._view.state_dict(),
            "last_refusal": self._handler.last_refusal,
            "control": {
                "you": holder is not None and holder == session,
                "held": holder is not None,
            },
            "params": [p.as_dict() for p in self._view.param_inputs()],
        }

    async def _state(self, request: web.Request) -> web.StreamResponse:
        return _json_response(self._page_state(request.cookies.get(SESSION_COOKIE)))

    # ---- live frames and state over the WebSocket ---------------------------------

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        session = request.cookies.get(SESSION_COOKIE)
        if session is None:
            return _refusal(400, "no operator session: load the page first", "no_session")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=self.config.max_request_bytes)
        await ws.prepare(request)
        self._sockets.add(ws)
        self.lease.page_opened(session)
        reader = asyncio.create_task(self._read_socket(ws, session))
        try:
            await self._feed_socket(ws, session, reader)
        finally:
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reader
            self._sockets.discard(ws)
            self.lease.page_closed(session)
        return ws

    async def _read_socket(self, ws: web.WebSocketResponse, session: str) -> None:
        async for msg in ws:  # the page sends nothing but pings; note them as activity
            if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY):
                self.lease.touch(session)

    async def _feed_socket(
        self, ws: web.WebSocketResponse, session: str, reader: asyncio.Task[None]
    ) -> None:
        period_s = 1.0 / self.config.frame_hz
        next_state_s = 0.0
        sent_seq = -1
        while not ws.closed and not reader.done():
            now = time.monotonic()
            try:
                if now >= next_state_s:
                    next_state_s = now + _STATE_PERIOD_S
                    text = json.dumps(to_json_safe(self._page_state(session)))
                    await asyncio.wait_for(ws.send_str(text), _SEND_TIMEOUT_S)
                packet = self._packet
                if packet is not None and packet.seq != sent_seq:
                    sent_seq = packet.seq
                    await asyncio.wait_for(ws.send_str(packet.header), _SEND_TIMEOUT_S)
                    await asyncio.wait_for(ws.send_bytes(packet.jpeg), _SEND_TIMEOUT_S)
            except (ConnectionError, TimeoutError, RuntimeError) as exc:
                _log.info("operator page: closing a page that stopped reading (%s)", exc)
                await ws.close()
                return
            await asyncio.sleep(min(period_s, _STATE_PERIOD_S))

    async def _encode_frames(self) -> None:
        """Encode the newest frame at ``ui.frame_hz`` while a page is open (newest wins)."""
        period_s = 1.0 / self.config.frame_hz
        seq, last_index = 0, None
        while True:
            await asyncio.sleep(period_s)
            frame = self._view.latest_frame()
            if not self._sockets or frame is None or frame.index == last_index:
                continue
            try:
                jpeg = await asyncio.to_thread(
                    self._view.frame_jpeg, frame, self.config.frame_width_px,
                    self.config.jpeg_quality,
                )  # fmt: skip
            except Exception:  # a bad frame must not stop the page
                _log.exception("operator page: frame encoding failed")
                continue
            if jpeg is None:
                continue
            seq, last_index = seq + 1, frame.index
            header = {
                "type": "frame",
                "seq": seq,
                "frame_ts": frame_ts_of(frame.t_capture_s, self._wall_clock_s),
                "width_px": frame.width_px,
                "height_px": frame.height_px,
            }
            self._packet = _FramePacket(seq, json.dumps(header), jpeg)

    # ---- commands ----------------------------------------------------------------

    async def _control(self, request: web.Request) -> web.StreamResponse:
        session = request.cookies.get(SESSION_COOKIE)
        body = await self._json_body(request)
        if isinstance(body, web.Response):
            return body
        take = body.get("take") if isinstance(body, dict) else None
        if not isinstance(take, bool):
            return _refusal(400, 'body must be {"take": true} or {"take": false}', "bad_body")
        if session is None:
            return _refusal(400, "no operator session: load the page first", "no_session")
        if take and not self.lease.take(session):
            return _refusal(409, "another operator holds control", "read_only")
        if not take:
            self.lease.release(session)
        return _json_response({"status": "accepted", "control": {"you": take}})

    async def _json_body(self, request: web.Request) -> Any:
        refusal = _not_json(request)
        if refusal is not None:
            return refusal
        raw = await request.read()
        try:
            return json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            return _refusal(400, f"body is not JSON: {exc}", "malformed_json")

    async def _command(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["command"]
        refusal = _not_json(request)
        if refusal is not None:
            return refusal
        raw = await request.read()
        session = request.cookies.get(SESSION_COOKIE)
        if not self.lease.take(session):
            reason = (
                "read-only: another operator holds control"
                if session is not None
                else "no operator session: load the page first"
            )
            self._handler.refused(name, reason)
            return _refusal(403, reason, "read_only")
        frame = self._view.latest_frame()
        size = (frame.width_px, frame.height_px) if frame is not None else None
        now_s = self._wall_clock_s()
        result = parse_command(
            name, raw, False, now_s,
            max_payload_bytes=self.config.max_request_bytes,
            stale_command_s=self._stale_command_s,
            frame_size_px=size,
        )  # fmt: skip
        if isinstance(result, SetCommand):
            set_refusal = self._view.validate_set(result.as_dict())
            if set_refusal is not None:
                result = CommandError(
                    CommandErrorKind.REJECTED_PARAM, set_refusal, result.name, result.request_id
                )
        if isinstance(result, CommandError):
            self._handler.refused(result.command or name, result.reason)
            body = reply_payload(
                result.request_id, result.command, False, result.reason, now_s, result.kind.value
            )
            return web.Response(body=body, status=400, content_type="application/json")
        accepted, reason = await self._handler.apply(result, "ui")
        body = reply_payload(
            result.request_id, result.name, accepted, None if accepted else reason,
            self._wall_clock_s(),
        )  # fmt: skip
        return web.Response(body=body, status=200 if accepted else 409,
                            content_type="application/json")  # fmt: skip
