"""The sim autopilot's link stamps each datagram with its kernel arrival time."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot.link import MavlinkUdpLink


def _wall_minus_monotonic_s() -> float:
    return time.time() - time.monotonic()


def _late_read(link: MavlinkUdpLink) -> tuple[float, float, float, list]:
    """Send one heartbeat, read it 0.3 s later: (before the send, after it, read,
    messages). On loopback the datagram arrives during or just after the send call, so
    its arrival is bracketed by the send however long a loaded machine stalls before it."""
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        encoder = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        t_before = time.monotonic()
        sender.sendto(msg.pack(encoder), ("127.0.0.1", link.local_port))
        t_after = time.monotonic()
        time.sleep(0.3)  # the reader is late
        deadline = time.monotonic() + 2.0
        received: list = []
        while not received and time.monotonic() < deadline:
            received = link.receive()
        return t_before, t_after, time.monotonic(), received
    finally:
        sender.close()


def test_arrival_time_is_when_the_datagram_arrived_not_when_it_was_read() -> None:
    """The kernel stamps on the wall clock, converted at read time: exact while the wall
    clock is not adjusted in between, so an attempt during an adjustment is repeated.
    So is one whose datagram the kernel delivered late: on a loaded machine loopback
    delivery can wait for the reader's own system call, and the kernel's stamp is then
    rightly the read time. A link that stamps at read time fails every attempt."""
    link = MavlinkUdpLink("api", "127.0.0.1", 9)
    try:
        for _attempt in range(5):
            offset_before = _wall_minus_monotonic_s()
            t_before, t_after, t_read, received = _late_read(link)
            steady_clock = abs(_wall_minus_monotonic_s() - offset_before) < 0.005
            delivered = bool(received) and received[0].arrival_monotonic_s < t_after + 0.1
            if steady_clock and delivered:
                break
        assert [m.get_type() for m in received] == ["HEARTBEAT"]
        arrival = received[0].arrival_monotonic_s
        assert t_before - 0.01 <= arrival < t_after + 0.1
        assert t_read - arrival > 0.2
    finally:
        link.close()
