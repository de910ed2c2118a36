"""Latency of the I/O boundary: command parsing, MQTT command round trips, setpoint delivery.

Prints one JSON line:

- ``parse_us``: median cost of ``parse_command`` on a valid select and on a bad one;
- ``mqtt_round_trip_ms``: operator publishes a command (QoS 1) -> the vehicle's link
  parses it -> the app accepts -> the operator has the reply; median and p95, through
  a real mosquitto with ``set_tcp_nodelay`` on and off, measured side by side;
- ``setpoint_ms``: ``MavsdkFlightLink.send`` called -> the sim autopilot has the
  SET_POSITION_TARGET_LOCAL_NED (median, p95).

Run from the repo root: ``PYTHONPATH=. python bench/io_latency.py [--n 200]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import socket
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import aiomqtt

from follow.config import FlightConfig
from follow.core.types import VelocityCommand
from follow.flight_link import MavsdkFlightLink
from follow.mqtt import MqttLink, MqttSettings, parse_command
from sim.autopilot import AutopilotConfig, SimVehicle
from tests.follow.mosquitto import MosquittoBroker


def _stats_ms(samples_s: list[float]) -> dict[str, float]:
    ordered = sorted(samples_s)
    p95 = ordered[min(len(ordered) - 1, int(0.95 * len(ordered)))]
    return {"median": round(statistics.median(ordered) * 1e3, 3), "p95": round(p95 * 1e3, 3)}


def bench_parse(n: int) -> dict[str, float]:
    good = b'{"v":1,"request_id":"r1","box_norm":[0.1,0.2,0.3,0.4],"frame_ts":99.5}'
    bad = b'{"v":1,"request_id":"r1","box_norm":[0.8,0.2,0.3,NaN]}'
    out = {}
    for name, payload in (("valid_select", good), ("bad_select", bad)):
        times = []
        for _ in range(n * 10):
            t0 = time.perf_counter()
            parse_command("select", payload, False, 100.0)
            times.append(time.perf_counter() - t0)
        out[name] = round(statistics.median(times) * 1e6, 2)
    return out


async def _round_trips(port: int, n: int) -> list[float]:
    settings = MqttSettings(port=port, prefix="bench", vehicle_id="v")
    nodelay = ((socket.IPPROTO_TCP, socket.TCP_NODELAY, 1),)
    async with (
        aiomqtt.Client(
            "127.0.0.1", port, protocol=aiomqtt.ProtocolVersion.V5, socket_options=nodelay
        ) as op,
        MqttLink(settings) as link,
    ):
        assert await link.wait_connected(10.0)
        await op.subscribe(link.topics.reply, qos=1)

        async def vehicle() -> None:
            while True:
                cmd = await link.next_command()
                if cmd is not None:
                    await link.accept(cmd)

        task = asyncio.create_task(vehicle())
        samples = []
        messages = op.messages
        for i in range(n + 10):
            body = json.dumps({"v": 1, "request_id": f"r{i}", "box_norm": [0.1, 0.1, 0.2, 0.2]})
            t0 = time.perf_counter()
            await op.publish(link.topics.command("select"), body, qos=1)
            reply = await asyncio.wait_for(messages.__anext__(), 10.0)
            assert json.loads(reply.payload)["request_id"] == f"r{i}"  # type: ignore[arg-type]
            if i >= 10:
                samples.append(time.perf_counter() - t0)
        task.cancel()
        return samples


def bench_mqtt(n: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, nodelay in (("nodelay_on", True), ("nodelay_off", False)):
            broker = MosquittoBroker(Path(tmp) / label)
            if not nodelay:
                text = broker.conf_path.read_text().replace("set_tcp_nodelay true\n", "")
                broker.conf_path.write_text(text)
            with broker:
                out[label] = _stats_ms(asyncio.run(_round_trips(broker.port, n)))
    return out


async def _setpoints(port: int, vehicle: SimVehicle, n: int) -> list[float]:
    link = MavsdkFlightLink(FlightConfig(url=f"udpin://127.0.0.1:{port}"), require_health=False)
    samples = []
    async with link:
        await link.start_offboard(VelocityCommand.zero())
        for i in range(n):
            vx = 0.001 * (i + 1)
            t0 = time.monotonic()
            await link.send(VelocityCommand(forward_m_s=vx))
            deadline = t0 + 2.0
            while time.monotonic() < deadline:
                last = vehicle.last_setpoint()
                if last is not None and abs(last.vx - vx) < 1e-6:
                    samples.append(last.t_monotonic_s - t0)
                    break
                await asyncio.sleep(0.0005)
        await link.stop_offboard()
    return samples


def bench_setpoints(n: int) -> dict[str, float]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    with SimVehicle(api_port=port, config=AutopilotConfig(boot_health_delay_s=0.2)) as vehicle:
        return _stats_ms(asyncio.run(_setpoints(port, vehicle, n)))


def main() -> None:
    """Run the benchmarks and print one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=200, help="samples per figure")
    args = parser.parse_args()
    result = {
        "parse_us": bench_parse(args.n),
        "mqtt_round_trip_ms": bench_mqtt(args.n),
        "setpoint_ms": bench_setpoints(args.n),
        "n": args.n,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
