"""The operator page's rules on their own: token file, Host and Origin checks, the control
lease, the parameter bounds, the ui config; and the shared command handler."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from follow.commands.handler import CommandHandler
from follow.config import ConfigError, SafetyConfig, load_config
from follow.config.controller import ControllerConfig
from follow.control.controller import FollowController
from follow.core.types import Frame
from follow.mqtt.commands import (
    CancelCommand,
    EngageCommand,
    HoldCommand,
    SelectCommand,
    SelectionKind,
    SetCommand,
)
from follow.operator_ui.access import (
    AccessPolicy,
    ControlLease,
    OperatorUiError,
    host_name,
    read_token_file,
)
from follow.operator_ui.params import PAGE_PARAMS, param_inputs


def test_token_file_is_read_and_a_short_or_missing_one_names_the_field(tmp_path: Path) -> None:
    good = tmp_path / "t"
    good.write_text("  abcdefghijklmnop1234 \n")
    assert read_token_file(good) == "abcdefghijklmnop1234"
    short = tmp_path / "s"
    short.write_text("short")
    with pytest.raises(OperatorUiError, match=r"ui\.token_file: .* 5 characters"):
        read_token_file(short)
    with pytest.raises(OperatorUiError, match=r"ui\.token_file: cannot read"):
        read_token_file(tmp_path / "missing")


@pytest.mark.parametrize(
    ("header", "name"),
    [("127.0.0.1:8080", "127.0.0.1"), ("[::1]:8080", "::1"), ("LocalHost", "localhost"),
     ("drone.local:80", "drone.local"), ("::1", "::1")],
)  # fmt: skip
def test_host_name(header: str, name: str) -> None:
    assert host_name(header) == name


def test_host_check_refuses_a_rebinding_name_on_loopback() -> None:
    policy = AccessPolicy("127.0.0.1")
    assert policy.check_host("127.0.0.1:8080") is None
    assert policy.check_host("localhost:8080") is None
    reason = policy.check_host("attacker.example:8080")
    assert reason is not None and "attacker.example" in reason
    assert policy.check_host(None) is not None
    wildcard = AccessPolicy("0.0.0.0", token="t" * 20)
    assert wildcard.check_host("10.0.0.7:8080") is None  # the token guards it
    pinned = AccessPolicy("0.0.0.0", token="t" * 20, allowed_hosts=("drone.local",))
    assert pinned.check_host("drone.local:8080") is None
    assert pinned.check_host("10.0.0.7:8080") is not None


def test_origin_check_is_same_origin_only() -> None:
    policy = AccessPolicy("127.0.0.1")
    assert policy.check_origin("http://127.0.0.1:8080", "127.0.0.1:8080", "same-origin") is None
    assert policy.check_origin(None, "127.0.0.1:8080", None) is None  # a script, not a page
    assert policy.check_origin("http://evil.example", "127.0.0.1:8080", None) is not None
    assert policy.check_origin("http://127.0.0.1:9999", "127.0.0.1:8080", None) is not None
    assert policy.check_origin("null", "127.0.0.1:8080", None) is not None
    assert policy.check_origin(None, "127.0.0.1:8080", "cross-site") is not None
    assert policy.check_origin(None, "127.0.0.1:8080", "same-site") is not None


def test_token_check() -> None:
    assert AccessPolicy("127.0.0.1").check_token(None) is None
    policy = AccessPolicy("0.0.0.0", token="s3cret-s3cret-s3cret")
    assert policy.check_token("s3cret-s3cret-s3cret") is None
    missing, wrong = policy.check_token(None), policy.check_token("s3cret")
    assert missing is not None and "required" in missing
    assert wrong == "wrong token"


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_control_lease_one_operator_at_a_time() -> None:
    clock = _Clock()
    lease = ControlLease(idle_s=30.0, clock=clock)
    assert lease.page_opened("alice") is True
    assert lease.page_opened("bob") is False
    assert lease.holds("alice") and not lease.holds("bob") and not lease.holds(None)
    assert lease.take("bob") is False
    assert lease.release("bob") is False  # only the holder hands it back
    lease.page_opened("alice")  # a second tab of alice
    lease.page_closed("alice")
    assert lease.holds("alice")  # one of her pages is still open
    clock.t = 1000.0
    assert lease.holds("alice")  # an open page never expires
    lease.page_closed("alice")
    assert lease.holder is None
    assert lease.take("bob") is True


def test_control_lease_expires_without_a_page_and_without_requests() -> None:
    clock = _Clock()
    lease = ControlLease(idle_s=30.0, clock=clock)
    assert lease.take("script")  # acted without a page open
    clock.t = 20.0
    lease.touch("script")
    clock.t = 45.0
    assert lease.holds("script")  # 25 s since the last request
    clock.t = 51.0
    assert lease.holder is None
    assert lease.take("other")


def test_param_inputs_carry_the_config_bounds_narrowed_by_the_envelope() -> None:
    safety = SafetyConfig(min_height_m=3.0, max_height_m=20.0, max_target_distance_m=40.0)
    inputs = {p.name: p for p in param_inputs(ControllerConfig(), safety)}
    assert tuple(inputs) == PAGE_PARAMS
    assert (inputs["follow_height_m"].min, inputs["follow_height_m"].max) == (3.0, 20.0)
    top = inputs["follow_distance_m"].max
    assert top is not None and 39.9 < top < 40.0
    kp = inputs["yaw.kp_per_s"]
    assert (kp.min, kp.max) == (0.0, 20.0) and kp.value == ControllerConfig().yaw.kp_per_s
    controller = FollowController(ControllerConfig(), safety)
    for p in inputs.values():  # the page's bounds are ones the set command accepts
        assert p.max is not None
        controller.set_param(p.name, p.max)
        if p.min is not None:
            controller.set_param(p.name, p.min)


def test_ui_off_loopback_needs_a_token_file() -> None:
    with pytest.raises(ConfigError, match=r"ui\.token_file: required"):
        load_config(None, ["ui.enabled=true", "ui.host=0.0.0.0"])
    config = load_config(None, ["ui.enabled=true", "ui.host=127.0.0.2"])
    assert config.ui.token_file is None  # any loopback address may go without


class _Actions:
    """The app's operator surface, recorded (the handler's boundary)."""

    def __init__(self) -> None:
        self.controller = FollowController(ControllerConfig())
        self.calls: list[str] = []
        self.records: list[tuple[str, dict[str, Any]]] = []
        self.frame = Frame(index=3, t_capture_s=0.0, image_bgr=np.zeros((480, 640, 3), np.uint8))
        self.in_select = 0
        self.overlap = False

    def latest_frame(self) -> Frame | None:
        return self.frame

    def frame_at_ts(self, frame_ts: float) -> Frame | None:
        return self.frame if frame_ts == 1.0 else None

    async def select_and_wait(self, box: Any, frame: Any = None) -> tuple[bool, str]:
        self.in_select += 1
        self.overlap |= self.in_select > 1
        await asyncio.sleep(0.05)
        self.in_select -= 1
        self.calls.append(f"select {tuple(round(v) for v in box)}")
        return True, "target selected"

    async def cancel_and_stop(self) -> tuple[bool, str]:
        self.calls.append("cancel")
        raise RuntimeError("boom")

    async def engage(self) -> tuple[bool, str]:
        self.calls.append("engage")
        return False, "no confirmed target"

    async def disengage(self) -> tuple[bool, str]:
        self.calls.append("disengage")
        return True, "disengaged"

    async def hold(self, reason: str) -> tuple[bool, str]:
        self.calls.append(f"hold: {reason}")
        return True, reason

    def set_params(self, params: dict[str, Any]) -> tuple[bool, str]:
        for name, value in params.items():
            self.controller.set_param(name, value)
        self.records.append(("set", {"params": dict(params)}))
        return True, "set"


def test_command_handler_serialises_records_and_keeps_the_last_refusal() -> None:
    actions = _Actions()
    exchanges: list[tuple[str, str, str]] = []
    handler = CommandHandler(actions, lambda via, d, topic, _p: exchanges.append((via, d, topic)))
    box = SelectCommand("a", SelectionKind.BOX, (0.25, 0.25, 0.25, 0.25), True)

    async def run() -> list[tuple[bool, str]]:
        first = await asyncio.gather(handler.apply(box, "mqtt"), handler.apply(box, "ui"))
        rest = [
            await handler.apply(EngageCommand("b"), "ui"),
            await handler.apply(HoldCommand("c"), "ui"),
            await handler.apply(CancelCommand("d"), "gcs"),
            await handler.apply(SetCommand("e", (("yaw.kp_per_s", 99.0),)), "ui"),
            await handler.apply(SetCommand("f", (("yaw.kp_per_s", 2.0),)), "ui"),
            await handler.apply(
                SelectCommand("g", SelectionKind.POINT, (0.5, 0.5), True, frame_ts=7.0), "ui"
            ),
        ]
        return [*first, *rest]

    results = asyncio.run(run())
    assert not actions.overlap  # one command at a time, whichever way it came
    assert actions.calls[:2] == ["select (160, 120, 160, 120)"] * 2
    assert results[2] == (False, "no confirmed target")
    assert actions.calls[3] == "hold: the operator asked to hold"
    assert results[4] == (False, "RuntimeError: boom")  # a failing command is a refusal
    assert results[5][0] is False and "yaw.kp_per_s" in results[5][1]
    assert actions.controller.config.yaw.kp_per_s == 2.0  # only the good set applied
    assert actions.records == [("set", {"params": {"yaw.kp_per_s": 2.0}})]
    assert results[7] == (False, "the frame named by frame_ts is no longer kept")
    assert handler.last_refusal == "select: the frame named by frame_ts is no longer kept"
    assert exchanges[:2] == [("mqtt", "in", "select"), ("mqtt", "out", "reply")]
    assert ("gcs", "in", "cancel") in exchanges
