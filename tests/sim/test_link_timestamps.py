"""The sim autopilot's link stamps each datagram with its kernel arrival time."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot.link import MavlinkUdpLink


def test_arrival_time_is_when_the_datagram_arrived_not_when_it_was_read() -> None:
    link = MavlinkUdpLink("api", "127.0.0.1", 9)
    try:
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        encoder = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        t_sent = time.monotonic()
        sender.sendto(msg.pack(encoder), ("127.0.0.1", link.local_port))
        time.sleep(0.3)  # the reader is late
        deadline = time.monotonic() + 2.0
        received = []
        while not received and time.monotonic() < deadline:
            received = link.receive()
        t_read = time.monotonic()
        assert [m.get_type() for m in received] == ["HEARTBEAT"]
        arrival = received[0].arrival_monotonic_s
        assert t_sent - 0.01 <= arrival < t_sent + 0.1
        assert t_read - arrival > 0.2
        sender.close()
    finally:
        link.close()
