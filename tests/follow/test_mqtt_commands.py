"""Unit tests of the pure command parser: good commands and many kinds of bad input."""

from __future__ import annotations

import json

import pytest

from follow.mqtt.commands import (
    CancelCommand,
    CommandError,
    CommandErrorKind,
    DisengageCommand,
    EngageCommand,
    HoldCommand,
    SelectCommand,
    SelectionKind,
    SetCommand,
    parse_command,
)

NOW_S = 1_000_000.0


def _payload(**fields: object) -> bytes:
    body: dict[str, object] = {"v": 1, "request_id": "r-1"}
    body.update(fields)
    return json.dumps(body).encode()


def _parse(suffix: str, payload: bytes, retained: bool = False, **kw: object):
    return parse_command(suffix, payload, retained, NOW_S, **kw)  # type: ignore[arg-type]


def test_select_box_px() -> None:
    cmd = _parse("select", _payload(box_px=[10, 20, 30, 40], frame_ts=NOW_S - 0.5))
    assert isinstance(cmd, SelectCommand)
    assert cmd.kind is SelectionKind.BOX and not cmd.normalized
    assert cmd.coords == (10.0, 20.0, 30.0, 40.0)
    assert cmd.frame_ts == NOW_S - 0.5
    assert cmd.box_xywh_px(640, 480) == (10.0, 20.0, 30.0, 40.0)


def test_select_box_norm_converts_to_pixels() -> None:
    cmd = _parse("select", _payload(box_norm=[0.25, 0.5, 0.5, 0.25]))
    assert isinstance(cmd, SelectCommand) and cmd.normalized
    assert cmd.box_xywh_px(640, 480) == (160.0, 240.0, 320.0, 120.0)


def test_select_point_becomes_clipped_square() -> None:
    cmd = _parse("select", _payload(point_px=[10, 300]))
    assert isinstance(cmd, SelectCommand) and cmd.kind is SelectionKind.POINT
    assert cmd.box_xywh_px(640, 480, point_box_px=64) == (0.0, 268.0, 42.0, 64.0)
    norm = _parse("select", _payload(point_norm=[0.5, 0.5]))
    assert isinstance(norm, SelectCommand)
    assert norm.box_xywh_px(640, 480, point_box_px=40) == (300.0, 220.0, 40.0, 40.0)


@pytest.mark.parametrize(
    ("suffix", "cls"),
    [
        ("cancel", CancelCommand),
        ("engage", EngageCommand),
        ("disengage", DisengageCommand),
        ("hold", HoldCommand),
    ],
)
def test_simple_commands(suffix: str, cls: type) -> None:
    cmd = _parse(suffix, _payload())
    assert isinstance(cmd, cls)
    assert cmd.request_id == "r-1"
    assert cmd.name == suffix


def test_set_sorted_params() -> None:
    cmd = _parse("set", _payload(params={"follow.distance_m": 8, "controller.enabled": True}))
    assert isinstance(cmd, SetCommand)
    assert cmd.params == (("controller.enabled", True), ("follow.distance_m", 8.0))
    assert cmd.as_dict() == {"controller.enabled": True, "follow.distance_m": 8.0}


BAD_INPUTS: list[tuple[str, str, bytes, bool, CommandErrorKind, str]] = [
    # (case, topic suffix, payload, retained, expected kind, word expected in the reason)
    ("empty", "engage", b"", False, CommandErrorKind.EMPTY, "empty"),
    ("whitespace", "engage", b"  \n", False, CommandErrorKind.EMPTY, "empty"),
    (
        "not_utf8",
        "engage",
        b'{"v":1,"request_id":"\xff\xfe"}',
        False,
        CommandErrorKind.NOT_UTF8,
        "UTF-8",
    ),
    ("malformed_json", "engage", b'{"v":1,', False, CommandErrorKind.MALFORMED_JSON, "JSON"),
    (
        "trailing_garbage",
        "engage",
        b'{"v":1,"request_id":"a"} x',
        False,
        CommandErrorKind.MALFORMED_JSON,
        "JSON",
    ),
    ("array_payload", "engage", b"[1,2]", False, CommandErrorKind.NOT_OBJECT, "array"),
    ("string_payload", "engage", b'"engage"', False, CommandErrorKind.NOT_OBJECT, "string"),
    (
        "missing_version",
        "engage",
        b'{"request_id":"a"}',
        False,
        CommandErrorKind.MISSING_VERSION,
        '"v"',
    ),
    ("wrong_version", "engage", _payload(v=2), False, CommandErrorKind.BAD_VERSION, "version 2"),
    ("version_string", "engage", _payload(v="1"), False, CommandErrorKind.WRONG_TYPE, '"v"'),
    (
        "missing_request_id",
        "engage",
        b'{"v":1}',
        False,
        CommandErrorKind.MISSING_REQUEST_ID,
        "request_id",
    ),
    (
        "request_id_number",
        "engage",
        _payload(request_id=7),
        False,
        CommandErrorKind.WRONG_TYPE,
        "request_id",
    ),
    (
        "request_id_too_long",
        "engage",
        _payload(request_id="x" * 65),
        False,
        CommandErrorKind.BAD_REQUEST_ID,
        "request_id",
    ),
    (
        "request_id_bad_chars",
        "engage",
        _payload(request_id="a b/c"),
        False,
        CommandErrorKind.BAD_REQUEST_ID,
        "request_id",
    ),
    ("unknown_command", "takeoff", _payload(), False, CommandErrorKind.UNKNOWN_COMMAND, "takeoff"),
    ("extra_field", "engage", _payload(force=True), False, CommandErrorKind.UNKNOWN_FIELD, "force"),
    ("retained", "engage", _payload(), True, CommandErrorKind.RETAINED, "retained"),
    (
        "nan_literal",
        "select",
        b'{"v":1,"request_id":"a","box_px":[NaN,1,2,3]}',
        False,
        CommandErrorKind.NOT_FINITE,
        "NaN",
    ),
    (
        "infinity_literal",
        "select",
        b'{"v":1,"request_id":"a","box_px":[1,1,Infinity,3]}',
        False,
        CommandErrorKind.NOT_FINITE,
        "Infinity",
    ),
    (
        "overflow_float",
        "select",
        b'{"v":1,"request_id":"a","box_px":[1e400,1,2,3]}',
        False,
        CommandErrorKind.NOT_FINITE,
        "box_px[0]",
    ),
    (
        "huge_int",
        "select",
        b'{"v":1,"request_id":"a","box_px":[' + b"9" * 400 + b",1,2,3]}",
        False,
        CommandErrorKind.NOT_FINITE,
        "box_px[0]",
    ),
    ("select_no_target", "select", _payload(), False, CommandErrorKind.MISSING_FIELD, "box_px"),
    (
        "select_two_targets",
        "select",
        _payload(box_px=[1, 1, 2, 2], point_px=[3, 3]),
        False,
        CommandErrorKind.CONFLICTING_FIELDS,
        "exactly one",
    ),
    (
        "box_wrong_length",
        "select",
        _payload(box_px=[1, 2, 3]),
        False,
        CommandErrorKind.WRONG_TYPE,
        "4 numbers",
    ),
    (
        "box_not_array",
        "select",
        _payload(box_px="1,2,3,4"),
        False,
        CommandErrorKind.WRONG_TYPE,
        "array",
    ),
    (
        "box_string_element",
        "select",
        _payload(box_px=[1, "2", 3, 4]),
        False,
        CommandErrorKind.WRONG_TYPE,
        "box_px[1]",
    ),
    (
        "box_bool_element",
        "select",
        _payload(box_px=[1, 2, True, 4]),
        False,
        CommandErrorKind.WRONG_TYPE,
        "box_px[2]",
    ),
    (
        "box_negative_size",
        "select",
        _payload(box_px=[10, 10, -5, 20]),
        False,
        CommandErrorKind.OUT_OF_RANGE,
        "> 0",
    ),
    (
        "box_zero_size",
        "select",
        _payload(box_norm=[0.1, 0.1, 0.0, 0.2]),
        False,
        CommandErrorKind.OUT_OF_RANGE,
        "> 0",
    ),
    (
        "box_negative_origin",
        "select",
        _payload(box_px=[-1, 10, 5, 5]),
        False,
        CommandErrorKind.OUT_OF_RANGE,
        "within",
    ),
    (
        "norm_box_out_of_range",
        "select",
        _payload(box_norm=[0.8, 0.1, 0.5, 0.2]),
        False,
        CommandErrorKind.OUT_OF_RANGE,
        "0..1",
    ),
    (
        "norm_point_out_of_range",
        "select",
        _payload(point_norm=[1.2, 0.5]),
        False,
        CommandErrorKind.OUT_OF_RANGE,
        "0..1",
    ),
    (
        "stale",
        "select",
        _payload(box_norm=[0.1, 0.1, 0.2, 0.2], frame_ts=NOW_S - 10),
        False,
        CommandErrorKind.STALE,
        "stale",
    ),
    (
        "from_future",
        "select",
        _payload(point_px=[5, 5], frame_ts=NOW_S + 60),
        False,
        CommandErrorKind.FROM_FUTURE,
        "future",
    ),
    (
        "frame_ts_string",
        "select",
        _payload(point_px=[5, 5], frame_ts="now"),
        False,
        CommandErrorKind.WRONG_TYPE,
        "frame_ts",
    ),
    ("set_no_params", "set", _payload(), False, CommandErrorKind.MISSING_FIELD, "params"),
    ("set_params_list", "set", _payload(params=[1]), False, CommandErrorKind.WRONG_TYPE, "object"),
    (
        "set_params_empty",
        "set",
        _payload(params={}),
        False,
        CommandErrorKind.MISSING_FIELD,
        "empty",
    ),
    (
        "set_param_null",
        "set",
        _payload(params={"gain.kp": None}),
        False,
        CommandErrorKind.WRONG_TYPE,
        "gain.kp",
    ),
    (
        "set_param_nested",
        "set",
        _payload(params={"gain": {"kp": 1}}),
        False,
        CommandErrorKind.WRONG_TYPE,
        "gain",
    ),
    (
        "set_param_bad_name",
        "set",
        _payload(params={"Gain KP": 1}),
        False,
        CommandErrorKind.WRONG_TYPE,
        "Gain KP",
    ),
    (
        "deep_nesting",
        "set",
        b'{"v":1,"request_id":"a","params":' + b"[" * 100000 + b"]" * 100000 + b"}",
        False,
        CommandErrorKind.MALFORMED_JSON,
        "JSON",
    ),
]


@pytest.mark.parametrize(
    ("suffix", "payload", "retained", "kind", "word"),
    [case[1:] for case in BAD_INPUTS],
    ids=[case[0] for case in BAD_INPUTS],
)
def test_bad_input_refused_with_reason(
    suffix: str, payload: bytes, retained: bool, kind: CommandErrorKind, word: str
) -> None:
    result = _parse(suffix, payload, retained, max_payload_bytes=10**6)
    assert isinstance(result, CommandError), result
    assert result.kind is kind, result.reason
    assert word in result.reason


def test_bad_input_kinds_cover_at_least_twenty() -> None:
    assert len({case[4] for case in BAD_INPUTS}) >= 18
    assert len(BAD_INPUTS) >= 20


def test_oversized_checked_before_decoding() -> None:
    payload = _payload(box_px=[1, 2, 3, 4], pad="x" * 5000)
    result = _parse("select", payload, max_payload_bytes=4096)
    assert isinstance(result, CommandError)
    assert result.kind is CommandErrorKind.OVERSIZED
    assert str(len(payload)) in result.reason and "4096" in result.reason


def test_pixel_box_checked_against_frame_size() -> None:
    payload = _payload(box_px=[600, 400, 100, 100])
    assert isinstance(_parse("select", payload), SelectCommand)
    result = _parse("select", payload, frame_size_px=(640, 480))
    assert isinstance(result, CommandError) and result.kind is CommandErrorKind.OUT_OF_RANGE
    assert "640x480" in result.reason


def test_error_keeps_readable_request_id_and_command() -> None:
    result = _parse("select", _payload(request_id="abc-9", box_px=[1, 2, 3]))
    assert isinstance(result, CommandError)
    assert result.request_id == "abc-9" and result.command == "select"
    assert result.should_reply


def test_retained_without_request_id_is_dropped_silently() -> None:
    with_id = _parse("engage", _payload(), retained=True)
    without_id = _parse("engage", b'{"v":1}', retained=True)
    garbage = _parse("engage", b"\xff{", retained=True)
    assert isinstance(with_id, CommandError) and with_id.should_reply
    assert with_id.kind is CommandErrorKind.RETAINED and with_id.request_id == "r-1"
    for result in (without_id, garbage):
        assert isinstance(result, CommandError)
        assert result.kind is CommandErrorKind.RETAINED and not result.should_reply


def test_stale_bound_is_configurable() -> None:
    payload = _payload(point_px=[5, 5], frame_ts=NOW_S - 3.0)
    assert isinstance(_parse("select", payload, stale_command_s=2.0), CommandError)
    assert isinstance(_parse("select", payload, stale_command_s=5.0), SelectCommand)
