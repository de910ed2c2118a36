"""The operator page in a real browser (Debian's headless Chromium through Selenium),
served by the app flying the sim (real MAVSDK core, sim vehicle): the image updates, a
box dragged around the target selects it, Engage follows, Disengage stops."""

from __future__ import annotations

import asyncio
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from follow.core.types import FollowState
from tests.follow.app_harness import (
    REPO_ROOT,
    app_config,
    running_app,
    visible_truth_box,
    wait_until,
)
from tests.follow.browser import headless_chromium

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(240)]

ARTIFACTS = REPO_ROOT / "runs" / "test-artifacts"


def _free_tcp_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _in_browser(fn: Callable[..., Any], *args: Any) -> Any:
    """Run a blocking Selenium call off the event loop that flies the app."""
    return await asyncio.to_thread(fn, *args)


async def _wait_page(driver: Any, script: str, timeout_s: float, what: str) -> Any:
    """Poll a JavaScript expression on the page until it is truthy; its value."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    while True:
        value = await _in_browser(driver.execute_script, f"return {script};")
        if value:
            return value
        if asyncio.get_running_loop().time() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.1)


def _iou(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    ih = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = iw * ih
    return inter / (aw * ah + bw * bh - inter)


def _drag(driver: Any, start: tuple[float, float], end: tuple[float, float]) -> None:
    """Drag on the live image from ``start`` to ``end`` (CSS pixels from its top-left)."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    img = driver.find_element(By.ID, "live")
    rect = driver.execute_script("return arguments[0].getBoundingClientRect().toJSON();", img)
    cx, cy = rect["width"] / 2, rect["height"] / 2
    actions = ActionChains(driver, duration=50)
    actions.move_to_element_with_offset(img, round(start[0] - cx), round(start[1] - cy))
    actions.click_and_hold()
    actions.move_by_offset(round((end[0] - start[0]) / 2), round((end[1] - start[1]) / 2))
    actions.move_to_element_with_offset(img, round(end[0] - cx), round(end[1] - cy))
    actions.release()
    actions.perform()


def _click(driver: Any, element_id: str) -> None:
    from selenium.webdriver.common.by import By

    driver.find_element(By.ID, element_id).click()


def test_drag_select_engage_disengage_in_chromium(tmp_path: Path) -> None:
    port = _free_tcp_port()
    config = app_config("sim.select_target=false", "ui.enabled=true", f"ui.port={port}")

    async def scenario() -> dict[str, Any]:
        out: dict[str, Any] = {}
        async with running_app(config) as (app, _task):
            selections: list[tuple[Any, Any]] = []
            real_select = app.operator.select_and_wait

            async def seen_select(box: Any, frame: Any = None) -> tuple[bool, str]:
                selections.append((box, frame))
                return await real_select(box, frame)

            app.operator.select_and_wait = seen_select  # type: ignore[method-assign]
            driver = await _in_browser(headless_chromium, tmp_path / "chromium")
            try:
                await _in_browser(driver.get, f"http://127.0.0.1:{port}/")
                first = await _wait_page(
                    driver, "Number(document.getElementById('stage').dataset.frames) >= 1",
                    30.0, "the first live frame",
                )  # fmt: skip
                await _wait_page(
                    driver, "Number(document.getElementById('stage').dataset.frames) >= 4",
                    20.0, "the image to update",
                )  # fmt: skip
                out["image_updates"] = first
                await _wait_page(
                    driver, "document.getElementById('control').textContent === "
                    "'you have control'", 10.0, "control",
                )  # fmt: skip
                await wait_until(lambda: visible_truth_box(app) is not None, 30.0, "target")
                seen = visible_truth_box(app)
                assert seen is not None
                frame, (x, y, w, h) = seen
                shown_w = await _in_browser(
                    driver.execute_script,
                    "return document.getElementById('live').getBoundingClientRect().width;",
                )
                s = shown_w / frame.width_px  # CSS pixels per frame pixel
                pad_w, pad_h = 0.25 * w, 0.15 * h
                start = ((x - pad_w) * s, (y - pad_h) * s)
                end = ((x + w + pad_w) * s, (y + h + pad_h) * s)
                await _in_browser(_drag, driver, start, end)
                await _wait_page(
                    driver, "(document.getElementById('replies').dataset.last || '')"
                    ".startsWith('select:')", 15.0, "the select reply",
                )  # fmt: skip
                out["select_reply"] = await _in_browser(
                    driver.execute_script,
                    "return document.getElementById('replies').dataset.last;",
                )
                out["selections"] = list(selections)
                out["state_after_select"] = app.state
                await wait_until(
                    lambda: app.operator.engage_blocker() is None, 30.0, "engage allowed"
                )
                await _in_browser(_click, driver, "engage")
                await wait_until(lambda: app.state == FollowState.FOLLOWING, 15.0, "FOLLOWING")
                out["page_state_following"] = await _wait_page(
                    driver, "document.getElementById('state').textContent === 'FOLLOWING' && "
                    "document.getElementById('state').textContent", 10.0, "FOLLOWING on the page",
                )  # fmt: skip
                await asyncio.sleep(2.0)  # let the page show the vehicle moving
                await _in_browser(driver.execute_script, "window.scrollTo(0, 0);")
                shot = tmp_path / "operator-page.png"
                await _in_browser(driver.save_screenshot, str(shot))
                ARTIFACTS.mkdir(parents=True, exist_ok=True)
                shutil.copy(shot, ARTIFACTS / "operator-page.png")
                out["screenshot"] = shot.read_bytes()[:8]
                await _in_browser(_click, driver, "disengage")
                await wait_until(lambda: app.state == FollowState.TRACKING, 15.0, "TRACKING")
                out["page_state_after_disengage"] = await _wait_page(
                    driver, "document.getElementById('state').textContent === 'TRACKING' && "
                    "document.getElementById('state').textContent", 10.0, "TRACKING on the page",
                )  # fmt: skip
                out["last_reply"] = await _in_browser(
                    driver.execute_script,
                    "return document.getElementById('replies').dataset.last;",
                )
                out["truth_at_select"] = (frame, (x, y, w, h))
            finally:
                await _in_browser(driver.quit)
        return out

    out = asyncio.run(scenario())
    assert out["image_updates"]
    assert out["select_reply"] == "select:accepted", out["select_reply"]
    assert out["state_after_select"] == FollowState.TRACKING
    assert len(out["selections"]) == 1
    box, _frame = out["selections"][0]
    _, truth = out["truth_at_select"]
    # The dragged box (padded around the target) maps back onto the target in frame pixels.
    assert _iou(box, truth) > 0.3, (box, truth)
    bx, _, bw, _ = box
    tx, _, tw, _ = truth
    assert abs((bx + bw / 2) - (tx + tw / 2)) < 0.5 * tw + 10, (box, truth)
    assert out["page_state_following"] == "FOLLOWING"
    assert out["page_state_after_disengage"] == "TRACKING"
    assert out["last_reply"] == "disengage:accepted"
    assert out["screenshot"] == b"\x89PNG\r\n\x1a\n"
