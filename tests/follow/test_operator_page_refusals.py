"""The operator page's refusals, against ``follow run`` bound on 127.0.0.2 with a token
required by its config: no token, a wrong token, another site's page, an oversized body,
a foreign Host name, a malformed command, and a second operator while one holds control.
None of them changes the app's state."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from tests.follow.app_harness import REPO_ROOT, free_udp_port

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(240)]

HOST = "127.0.0.2"
TOKEN = "k3y-for-the-operator-page-0123456789"


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _start_app(tmp_path: Path, port: int) -> subprocess.Popen[str]:
    token_file = tmp_path / "ui-token"
    token_file.write_text(TOKEN + "\n")
    mav = free_udp_port()
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    return subprocess.Popen(
        [
            sys.executable, "-m", "follow", "run", "--ui-port", str(port),
            "--set", f"ui.host={HOST}", "--set", f"ui.token_file={token_file}",
            "--set", "sim.select_target=false", "--set", "tracker.type=oracle",
            "--set", f"sim.api_port={mav}", "--set", f"flight.url=udpin://127.0.0.1:{mav}",
            "--set", "flight.land_on_exit=false", "--duration", "300",
            "--no-video", "--no-status", "--out", str(tmp_path / "run"),
        ],
        cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip


class _Page:
    """Raw HTTP to the page: every header and cookie set by hand, nothing remembered."""

    def __init__(self, http: aiohttp.ClientSession, port: int) -> None:
        self.http = http
        self.base = f"http://{HOST}:{port}"
        self.origin = self.base

    async def get(self, path: str, cookies: str = "", **headers: str) -> tuple[int, Any, Any]:
        hdrs = {"Cookie": cookies, **headers} if cookies else dict(headers)
        async with self.http.get(self.base + path, headers=hdrs, allow_redirects=False) as r:
            body = await r.read()
            return r.status, _json_or_text(body), r.cookies

    async def post(
        self, path: str, body: bytes | str, cookies: str, origin: str | None = None, **headers: str
    ) -> tuple[int, Any]:
        hdrs = {"Cookie": cookies, "Content-Type": "application/json", **headers}
        hdrs["Origin"] = origin or self.origin
        data = body.encode() if isinstance(body, str) else body
        async with self.http.post(self.base + path, data=data, headers=hdrs) as r:
            return r.status, _json_or_text(await r.read())


def _json_or_text(body: bytes) -> Any:
    try:
        return json.loads(body)
    except ValueError:
        return body.decode(errors="replace")


async def _wait_up(page: _Page, app: subprocess.Popen[str], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if app.poll() is not None:
            raise AssertionError(f"follow run ended early:\n{app.stdout.read()[-3000:]}")  # type: ignore[union-attr]
        try:
            status, _, _ = await page.get("/api/state", Authorization=f"Bearer {TOKEN}")
            if status == 200:
                return
        except aiohttp.ClientError:
            pass
        await asyncio.sleep(0.5)
    raise AssertionError("the operator page did not come up")


async def _operator(page: _Page) -> str:
    """Log in with the token; the Cookie header of a new operator session."""
    status, _, cookies = await page.get(f"/?token={TOKEN}")
    assert status == 303, status
    token_cookie = cookies["sf_token"].value
    assert token_cookie == TOKEN
    status, text, cookies = await page.get("/", cookies=f"sf_token={token_cookie}")
    assert status == 200 and "siamfollow operator" in text
    return f"sf_token={token_cookie}; sf_session={cookies['sf_session'].value}"


async def _scenario(page: _Page, app: subprocess.Popen[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    await _wait_up(page, app, 120.0)
    out["no_token_page"] = await page.get("/")
    out["no_token_state"] = await page.get("/api/state")
    out["wrong_token_login"] = await page.get("/?token=not-the-token-at-all")
    out["wrong_token_header"] = await page.get("/api/state", Authorization="Bearer nope-nope")
    out["wrong_token_cookie"] = await page.get("/api/state", cookies="sf_token=nope-nope")
    out["foreign_host"] = await page.get(
        "/api/state", Authorization=f"Bearer {TOKEN}", Host="evil.example:80"
    )
    alice = await _operator(page)
    ws = await page.http.ws_connect(
        page.base + "/ws", headers={"Cookie": alice, "Origin": page.origin}
    )
    try:
        first = await ws.receive_json(timeout=10.0)
        out["alice_control"] = first["control"]
        out["state_before"] = first["state"]["state"]
        try:
            await page.http.ws_connect(
                page.base + "/ws", headers={"Cookie": alice, "Origin": "http://evil.example"}
            )
            out["cross_origin_ws"] = "opened"
        except aiohttp.WSServerHandshakeError as exc:
            out["cross_origin_ws"] = exc.status
        cmd = json.dumps({"v": 1, "request_id": "x1"})
        out["cross_origin_post"] = await page.post(
            "/api/cmd/engage", cmd, alice, origin="http://evil.example"
        )
        out["cross_site_fetch"] = await page.post(
            "/api/cmd/engage", cmd, alice, **{"Sec-Fetch-Site": "cross-site"}
        )
        big = json.dumps({"v": 1, "request_id": "x2", "params": {"yaw.kd": "x" * 9000}})
        out["oversized"] = await page.post("/api/cmd/set", big, alice)
        out["malformed"] = await page.post("/api/cmd/select", "{not json", alice)
        too_fast = {"v": 1, "request_id": "x3", "params": {"yaw.kp_per_s": 999}}
        out["out_of_bounds_set"] = await page.post("/api/cmd/set", json.dumps(too_fast), alice)
        bob = await _operator(page)
        out["bob_state"] = await page.get("/api/state", cookies=bob)
        out["bob_engage"] = await page.post("/api/cmd/engage", cmd, bob)
        out["bob_take"] = await page.post("/api/control", '{"take": true}', bob)
        out["alice_state"] = await page.get("/api/state", cookies=alice)
    finally:
        await ws.close()
    await asyncio.sleep(0.5)
    out["bob_take_after_alice_left"] = await page.post("/api/control", '{"take": true}', bob)
    out["state_after"] = (await page.get("/api/state", cookies=bob))[1]
    return out


def test_refusals_on_a_token_guarded_page(tmp_path: Path) -> None:
    port = _free_port(HOST)
    app = _start_app(tmp_path, port)

    async def run() -> dict[str, Any]:
        async with aiohttp.ClientSession(cookie_jar=aiohttp.DummyCookieJar()) as http:
            return await _scenario(_Page(http, port), app)

    try:
        out = asyncio.run(run())
    finally:
        app.send_signal(signal.SIGINT)
        try:
            log, _ = app.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            app.kill()
            log, _ = app.communicate()
    assert app.returncode == 0, log[-3000:]

    status, body, _ = out["no_token_page"]
    assert status == 401 and body["error"] == "no_token" and "token" in body["reason"]
    assert out["no_token_state"][0] == 401
    for key in ("wrong_token_login", "wrong_token_header", "wrong_token_cookie"):
        status, body, _ = out[key]
        assert status == 401 and body["error"] == "bad_token", (key, body)
    status, body, _ = out["foreign_host"]
    assert status == 421 and "evil.example" in body["reason"]
    assert out["alice_control"] == {"you": True, "held": True}
    assert out["cross_origin_ws"] == 403
    for key in ("cross_origin_post", "cross_site_fetch"):
        status, body = out[key]
        assert status == 403 and body["error"] == "cross_origin", (key, body)
    status, body = out["oversized"]
    assert (
        status == 413 and body["error"] == "oversized" and "ui.max_request_bytes" in body["reason"]
    )
    status, body = out["malformed"]
    assert status == 400 and body["status"] == "rejected" and body["error"] == "malformed_json"
    status, body = out["out_of_bounds_set"]
    assert status == 400 and body["error"] == "rejected_param" and "yaw.kp_per_s" in body["reason"]
    status, body, _ = out["bob_state"]
    assert status == 200 and body["control"] == {"you": False, "held": True}
    status, body = out["bob_engage"]
    assert status == 403 and body["error"] == "read_only" and "another operator" in body["reason"]
    status, body = out["bob_take"]
    assert status == 409 and body["error"] == "read_only"
    assert out["alice_state"][1]["control"] == {"you": True, "held": True}
    status, body = out["bob_take_after_alice_left"]
    assert status == 200 and body["control"] == {"you": True}
    # Nothing refused changed the app: no target was ever selected or engaged.
    assert out["state_before"] == "IDLE"
    assert out["state_after"]["state"]["state"] == "IDLE"
    assert "read-only" in out["state_after"]["last_refusal"]
