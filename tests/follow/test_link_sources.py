"""One autopilot per link: the HEARTBEATs in a datagram, the second-source rule, the port."""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from follow.flight_link.sources import Heartbeat, SourceWatch, heartbeats_in
from follow.flight_link.udp_transport import PortInUseError, UdpTransport, udp_listen_address

PX4, ARDUPILOT, INVALID = 12, 3, 8
QUAD, GCS = 2, 6


def _frame(
    sysid: int, compid: int, mav_type: int = QUAD, autopilot: int = PX4, v1: bool = False
) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if v1:
        mav.WIRE_PROTOCOL_VERSION = "1.0"
    msg = mavlink2.MAVLink_heartbeat_message(mav_type, autopilot, 0, 0, 0, 3)
    return bytes(msg.pack(mav, force_mavlink1=v1))


def _attitude(sysid: int) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return bytes(mavlink2.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0).pack(mav))


def test_heartbeats_are_found_among_other_frames_in_both_versions() -> None:
    datagram = _attitude(1) + _frame(1, 1) + _frame(7, 1, v1=True) + _frame(255, 190, GCS, INVALID)
    beats = heartbeats_in(datagram)
    assert beats == [
        Heartbeat(1, 1, QUAD, PX4), Heartbeat(7, 1, QUAD, PX4), Heartbeat(255, 190, GCS, INVALID)
    ]  # fmt: skip
    assert [b.is_autopilot for b in beats] == [True, True, False]


def test_a_corrupt_heartbeat_is_not_counted() -> None:
    frame = bytearray(_frame(1, 1))
    frame[12] ^= 0xFF  # a payload byte: the checksum no longer matches
    assert heartbeats_in(bytes(frame)) == []
    assert heartbeats_in(b"\xfd\x09") == []  # cut short
    assert heartbeats_in(b"garbage that is not mavlink") == []


def test_a_second_address_claiming_the_autopilot_is_a_conflict_naming_both() -> None:
    watch = SourceWatch(stale_s=3.0)
    px4 = Heartbeat(1, 1, QUAD, PX4)
    watch.on_heartbeat(px4, ("127.0.0.1", 1000), 10.0)
    watch.on_heartbeat(px4, ("127.0.0.1", 1000), 11.0)
    assert watch.conflict == "" and watch.autopilot_address() == ("127.0.0.1", 1000)
    watch.on_heartbeat(px4, ("127.0.0.1", 2000), 11.5)
    assert watch.conflict == "" and watch.is_intruder(("127.0.0.1", 2000))  # waits
    watch.on_datagram(("127.0.0.1", 1000), 11.52)  # the first is still there: two at once
    assert watch.conflict == (
        "two autopilots claim system 1 component 1: 127.0.0.1:1000 and 127.0.0.1:2000"
    )
    assert watch.autopilot_address() == ("127.0.0.1", 1000)  # setpoints stay with the first
    assert watch.is_intruder(("127.0.0.1", 2000)) and not watch.is_intruder(("127.0.0.1", 1000))


def test_a_restarted_autopilot_on_a_new_port_is_no_conflict() -> None:
    watch = SourceWatch(stale_s=1.5)
    px4 = Heartbeat(1, 1, QUAD, PX4)
    watch.on_heartbeat(px4, ("127.0.0.1", 1000), 10.0)
    watch.on_datagram(("127.0.0.1", 1000), 10.6)  # telemetry between heartbeats
    watch.on_heartbeat(px4, ("127.0.0.1", 3000), 12.2)  # the first silent 1.6 s: gone
    assert watch.conflict == "" and watch.autopilot_address() == ("127.0.0.1", 3000)


def test_a_quick_restart_is_no_conflict_once_the_old_source_stays_silent() -> None:
    watch = SourceWatch(stale_s=1.5)
    px4 = Heartbeat(1, 1, QUAD, PX4)
    watch.on_heartbeat(px4, ("127.0.0.1", 1000), 10.0)
    watch.on_datagram(("127.0.0.1", 1000), 10.0)
    watch.on_heartbeat(px4, ("127.0.0.1", 3000), 11.0)  # back within 1 s, on a new port
    assert watch.is_intruder(("127.0.0.1", 3000))  # not yet trusted
    watch.on_heartbeat(px4, ("127.0.0.1", 3000), 12.0)  # the old one said nothing since
    assert watch.conflict == "" and watch.autopilot_address() == ("127.0.0.1", 3000)
    assert not watch.is_intruder(("127.0.0.1", 3000))


def test_a_heartbeat_that_changes_kind_is_a_conflict_and_others_are_ignored() -> None:
    seen: list[str] = []
    watch = SourceWatch(stale_s=3.0, on_conflict=seen.append)
    watch.on_heartbeat(Heartbeat(255, 190, GCS, INVALID), ("10.0.0.9", 14550), 1.0)
    watch.on_heartbeat(Heartbeat(255, 190, GCS, INVALID), ("10.0.0.8", 14550), 1.1)
    watch.on_heartbeat(Heartbeat(1, 1, QUAD, PX4), ("10.0.0.2", 14580), 1.2)
    assert watch.conflict == ""  # ground stations are not autopilots
    watch.on_heartbeat(Heartbeat(1, 1, QUAD, ARDUPILOT), ("10.0.0.2", 14580), 2.2)
    assert watch.conflict.startswith(
        "the HEARTBEAT of system 1 component 1 changed from autopilot 12"
    )
    assert seen == [watch.conflict]  # told once


@pytest.mark.parametrize(
    ("url", "address"),
    [
        ("udpin://127.0.0.1:14540", ("127.0.0.1", 14540)),
        ("udpin://0.0.0.0:14550", ("0.0.0.0", 14550)),
        ("udp://:14540", ("0.0.0.0", 14540)),
        ("udpout://127.0.0.1:14540", None),
        ("tcpout://127.0.0.1:5760", None),
        ("serial:///dev/ttyACM0:57600", None),
    ],
)
def test_only_listening_udp_urls_get_the_own_transport(url: str, address: object) -> None:
    assert udp_listen_address(url) == address


def test_a_port_bound_by_another_process_is_named_in_one_line() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
        other.bind(("127.0.0.1", 0))
        port = other.getsockname()[1]
        transport = UdpTransport(("127.0.0.1", port), SourceWatch(3.0))
        with pytest.raises(PortInUseError, match=f"UDP port {port} on 127.0.0.1 is already in use"):
            transport.open(lambda data: None)


def test_the_transport_sends_to_the_autopilot_only() -> None:
    got: list[bytes] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    watch = SourceWatch(3.0)
    transport = UdpTransport(("127.0.0.1", port), watch)
    transport.open(got.append)
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for sock in (vehicle, gcs):
            sock.bind(("127.0.0.1", 0))
        gcs.sendto(_frame(255, 190, GCS, INVALID), ("127.0.0.1", port))
        vehicle.sendto(_frame(1, 1), ("127.0.0.1", port))
        deadline = time.monotonic() + 5.0
        while watch.autopilot_address() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        transport.send(b"to the autopilot")
        vehicle.settimeout(2.0)
        gcs.settimeout(0.3)
        assert vehicle.recvfrom(100)[0] == b"to the autopilot"
        with pytest.raises(TimeoutError):
            gcs.recvfrom(100)
        assert len(got) == 2  # both datagrams reached MAVSDK's side
    finally:
        transport.close()
        vehicle.close()
        gcs.close()
