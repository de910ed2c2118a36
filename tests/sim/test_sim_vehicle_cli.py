"""``follow sim-vehicle`` as a process: serves MAVSDK and ground stations, stops on signals."""

from __future__ import annotations

import asyncio
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot import SimVehicle
from sim.scenario import load_scenario
from tests.sim.mavsdk_helpers import MavsdkSession, first_matching, free_udp_port

REPO_ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.integration


class VehicleProcess:
    """``python -m follow sim-vehicle ...`` with its stdout read on a thread."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "follow", "sim-vehicle", *args],
            cwd=REPO_ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line)

    def wait_for_line(self, text: str, timeout_s: float = 15.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            self.seen.append(line)
            if text in line:
                return line
        raise AssertionError(f"{text!r} not printed; got {self.seen}")

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int:
        self.proc.send_signal(sig)
        return self.proc.wait(timeout=timeout_s)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5)


@pytest.fixture
def process_factory() -> Iterator[list[VehicleProcess]]:
    started: list[VehicleProcess] = []
    yield started
    for p in started:
        p.kill()


def _recv_until(sock: socket.socket, kind: str, timeout_s: float) -> tuple[object, tuple]:
    parser = mavlink.MAVLink(None)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            data, addr = sock.recvfrom(65535)
        except TimeoutError:
            break
        for msg in parser.parse_buffer(data) or []:
            if msg.get_type() == kind:
                return msg, addr
    raise AssertionError(f"no {kind} within {timeout_s} s")


def test_standalone_serves_mavsdk_and_a_ground_station_then_stops_on_sigterm(
    process_factory: list[VehicleProcess],
) -> None:
    api, gcs = free_udp_port(), free_udp_port()
    gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs_sock.bind(("127.0.0.1", gcs))
    vp = VehicleProcess("--api-port", str(api), "--gcs-port", str(gcs))
    process_factory.append(vp)
    vp.wait_for_line(f"127.0.0.1:{api}")

    async def client() -> bool:
        session = await MavsdkSession.connect(api)
        try:
            return bool(await first_matching(session.telemetry.subscribe_health_all_ok(), bool, 15))
        finally:
            session.destroy()

    assert asyncio.run(client())

    # The ground-station link sends to the GCS port; it answers whoever talks to it.
    heartbeat, vehicle_addr = _recv_until(gcs_sock, "HEARTBEAT", 5)
    assert heartbeat.get_srcSystem() == 1 and heartbeat.get_srcComponent() == 1
    assert heartbeat.autopilot == mavlink.MAV_AUTOPILOT_PX4
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
        other.bind(("127.0.0.1", 0))
        encoder = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        request = mavlink.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1)
        other.sendto(request.pack(encoder), vehicle_addr)
        value, _ = _recv_until(other, "PARAM_VALUE", 5)
        assert value.param_id == "MIS_TAKEOFF_ALT" and value.param_value == pytest.approx(2.5)
    gcs_sock.close()

    assert vp.stop(signal.SIGTERM) == 0
    vp.wait_for_line("stopped", 2)


def test_sigint_stops_cleanly(process_factory: list[VehicleProcess]) -> None:
    vp = VehicleProcess("--api-port", str(free_udp_port()), "--gcs-port", "0")
    process_factory.append(vp)
    vp.wait_for_line("sending MAVLink")
    assert vp.stop(signal.SIGINT) == 0


_ORPHAN_PARENT = """
import os, subprocess, sys
child = subprocess.Popen(
    [sys.executable, "-m", "follow", "sim-vehicle", "--api-port", sys.argv[1],
     "--gcs-port", "0", "--exit-with-parent", str(os.getpid()), "--orphan-grace-s", "4"],
    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
)  # (an inherited stderr would hold the test's pipe open until the child ends)
for line in child.stdout:
    if "connect MAVSDK" in line:
        break
print(child.pid, flush=True)
os._exit(0)  # as if killed: no clean-up reaches the child
"""


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_vehicle_whose_parent_dies_stops_by_itself() -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    parent = subprocess.run(
        [sys.executable, "-c", _ORPHAN_PARENT, str(free_udp_port())],
        cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    child_pid = int(parent.stdout.split()[-1])
    try:
        time.sleep(1.0)  # within the grace it flies on (an autopilot outlives its companion)
        assert _running(child_pid), "the sim vehicle stopped before its grace ran out"
        deadline = time.monotonic() + 20.0
        while _running(child_pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _running(child_pid), "the sim vehicle outlived its parent's grace"
    finally:
        if _running(child_pid):
            os.kill(child_pid, signal.SIGKILL)


def test_bad_arguments_exit_2_and_name_the_problem(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nvehicle:\n  takeoff_alt_m: -3\n")
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    for args, expected in (
        (["--scenario", str(bad)], "takeoff_alt_m"),
        (["--param", "NO_SUCH_PARAM=1"], "NO_SUCH_PARAM"),
        (["--param", "COM_OF_LOSS_T"], "NAME=VALUE"),
        (["--api-port", "70000"], "api-port"),
        (["--home", "47.1,8.5"], "LAT,LON,ALT"),
        (["--home", "95,8.5,400"], "home_lat_deg"),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "follow", "sim-vehicle", "--gcs-port", "0", *args],
            cwd=REPO_ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert done.returncode == 2, (args, done.stderr)
        assert expected in done.stderr
    assert (
        "bad.yaml"
        in subprocess.run(
            [sys.executable, "-m", "follow", "sim-vehicle", "--scenario", str(bad)],
            cwd=REPO_ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=30,
        ).stderr
    )


def test_scenario_sets_start_pose_takeoff_altitude_and_wind(tmp_path: Path) -> None:
    data = yaml.safe_load((REPO_ROOT / "configs/scenarios/walking_person.yaml").read_text())
    data["vehicle"] = {
        "start_north_m": 12.0,
        "start_east_m": -4.0,
        "start_yaw_deg": 90.0,
        "takeoff_alt_m": 7.0,
    }
    data["wind"] = {"mean_north_m_s": 1.5, "mean_east_m_s": 0.0, "gust_std_m_s": 0.3}
    path = tmp_path / "start.yaml"
    path.write_text(yaml.safe_dump(data))
    vehicle = SimVehicle.from_scenario(load_scenario(path), api_port=free_udp_port())
    truth = vehicle.truth()
    assert (truth.pose.north_m, truth.pose.east_m) == (12.0, -4.0)
    assert truth.pose.yaw_rad == pytest.approx(1.5707963, abs=1e-6)
    assert truth.home_ned_m[:2] == (12.0, -4.0)
    assert vehicle.params.get("MIS_TAKEOFF_ALT") == 7.0
    assert vehicle.commander.vehicle.wind.mean_north_m_s == 1.5


def test_px4_sitl_example_flies_the_sim_vehicle_unchanged(
    process_factory: list[VehicleProcess],
) -> None:
    api = free_udp_port()
    vp = VehicleProcess("--api-port", str(api), "--gcs-port", "0", "--speed-factor", "2")
    process_factory.append(vp)
    vp.wait_for_line("sending MAVLink")
    env = dict(os.environ, MAVSDK_URL=f"udpin://127.0.0.1:{api}")
    done = subprocess.run(
        [sys.executable, str(REPO_ROOT / "examples" / "px4_offboard_velocity.py")],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "landed and disarmed" in done.stdout
    assert vp.stop() == 0
