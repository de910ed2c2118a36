"""The operator CLI against a real mosquitto and a vehicle-side MqttLink in a thread."""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Iterator

import pytest

from follow.cli import main
from follow.mqtt import MqttLink, MqttSettings, SelectCommand
from tests.follow.mosquitto import MosquittoBroker

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]


class _Vehicle:
    """Accepts select, rejects everything else; publishes a retained state."""

    def __init__(self, port: int) -> None:
        self.settings = MqttSettings(port=port, prefix="ops", vehicle_id="d1")
        self.received: list[object] = []
        self._ready = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=self._loop.run_until_complete, args=(self._main(),))

    async def _main(self) -> None:
        self._stop = asyncio.Event()
        async with MqttLink(self.settings) as link:
            assert await link.wait_connected(10.0)
            await link.publish_state({"state": "TRACKING"})
            self._ready.set()
            while not self._stop.is_set():
                cmd = await link.next_command(0.05)
                if cmd is None:
                    continue
                self.received.append(cmd)
                if isinstance(cmd, SelectCommand):
                    await link.accept(cmd)
                else:
                    await link.reject(cmd, "no confirmed target")

    def __enter__(self) -> _Vehicle:
        self._thread.start()
        assert self._ready.wait(15.0)
        return self

    def __exit__(self, *exc: object) -> None:
        assert self._stop is not None
        self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(15.0)
        self._loop.close()


@pytest.fixture
def vehicle(mosquitto: MosquittoBroker) -> Iterator[_Vehicle]:
    with _Vehicle(mosquitto.port) as v:
        yield v


def _args(port: int, *extra: str) -> list[str]:
    return [*extra, "--port", str(port), "--prefix", "ops", "--vehicle-id", "d1", "--timeout", "5"]


def test_select_accepted(vehicle: _Vehicle, capsys: pytest.CaptureFixture[str]) -> None:
    port = vehicle.settings.port
    assert main(_args(port, "select", "--norm-box", "0.1,0.2,0.3,0.4")) == 0
    reply = json.loads(capsys.readouterr().out)
    assert reply["status"] == "accepted" and reply["command"] == "select"
    cmd = vehicle.received[-1]
    assert isinstance(cmd, SelectCommand) and cmd.normalized
    assert cmd.coords == (0.1, 0.2, 0.3, 0.4) and cmd.request_id == reply["request_id"]
    assert main(_args(port, "select", "--point", "320,240")) == 0
    capsys.readouterr()


def test_engage_rejected_and_bad_box_named(
    vehicle: _Vehicle, capsys: pytest.CaptureFixture[str]
) -> None:
    port = vehicle.settings.port
    assert main(_args(port, "engage")) == 1
    assert json.loads(capsys.readouterr().out)["reason"] == "no confirmed target"
    assert main(_args(port, "select", "--box", "10,10,-4,20")) == 1
    reply = json.loads(capsys.readouterr().out)
    assert reply["error"] == "out_of_range" and "> 0" in reply["reason"]
    assert main(_args(port, "select", "--norm-box", "0.1,0.1,0.1,0.1", "--frame-ts", "1")) == 1
    assert "stale" in json.loads(capsys.readouterr().out)["reason"]
    assert len(vehicle.received) == 1  # only the engage reached the app


def test_status_prints_retained_state(
    vehicle: _Vehicle, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(_args(vehicle.settings.port, "status")) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["state"]["state"] == "TRACKING"
    assert status["availability"]["status"] == "online"


def test_no_vehicle_and_no_broker(
    mosquitto: MosquittoBroker, capsys: pytest.CaptureFixture[str]
) -> None:
    args = _args(mosquitto.port, "cancel")
    args[-1] = "0.5"
    assert main(args) == 3
    assert "no reply" in capsys.readouterr().err
    mosquitto.stop()
    assert main(args) == 3
    assert "broker" in capsys.readouterr().err


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (
        ["select", "--box", "1,2,3"],
        ["select", "--point", "1,nan"],
        ["select"],
        ["select", "--box", "1,2,3,4", "--point", "1,2"],
    ):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
    capsys.readouterr()
