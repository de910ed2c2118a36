"""The UDP side of a listening flight link (``udpin://``), run by the link itself.

MAVSDK's own UDP server hides where each datagram came from. For a ``udpin://HOST:PORT``
URL the link binds the socket itself and hands MAVSDK the bytes over a ``raw://``
connection, so that it can:

- say in one line when the port is already taken by another process (``PortInUseError``),
  instead of MAVSDK's bind error;
- see every HEARTBEAT with its source address (:class:`follow.flight_link.sources.SourceWatch`)
  and tell a second autopilot on the link;
- send MAVSDK's bytes to the one autopilot's address only (MAVSDK's server would send to
  every address it ever heard from), and keep a second autopilot's bytes from MAVSDK.

A daemon thread receives, so MAVSDK's acknowledgements still arrive while the event loop
is stuck (the dead-man's emergency stop waits for them); MAVSDK's thread sends.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import socket
import threading
import time
from collections.abc import Callable
from urllib.parse import urlsplit

from follow.flight_link.sources import Address, SourceWatch, heartbeats_in

__all__ = ["PortInUseError", "UdpTransport", "udp_listen_address"]

_log = logging.getLogger(__name__)
_RECV_TIMEOUT_S = 0.2
_RECENT_S = 3.0  # before the autopilot is known, bytes go to whoever sent within this


class PortInUseError(OSError):
    """The UDP port the link would listen on is bound by another process."""


def udp_listen_address(url: str) -> Address | None:
    """``(host, port)`` of a listening UDP URL (``udpin://HOST:PORT``, or MAVSDK's older
    ``udp://HOST:PORT`` / ``udp://:PORT``); None for any other kind of link."""
    parts = urlsplit(url)
    if parts.scheme not in ("udpin", "udp"):
        return None
    try:
        port = parts.port
    except ValueError:
        return None
    if port is None:
        return None
    return (parts.hostname or "0.0.0.0", port)


class UdpTransport:
    """One bound UDP socket between the autopilot and a MAVSDK ``raw://`` connection."""

    def __init__(
        self, address: Address, watch: SourceWatch, clock_s: Callable[[], float] = time.monotonic
    ) -> None:
        self.address = address
        self.watch = watch
        self._clock_s = clock_s
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._recent: dict[Address, float] = {}
        self._first: dict[Address, float] = {}
        self._deliver: Callable[[bytes], None] | None = None
        self.datagrams_in = 0
        self.datagrams_out = 0
        self.dropped = 0

    def open(self, deliver: Callable[[bytes], None]) -> None:
        """Bind the socket (``PortInUseError`` if another process has it) and start
        receiving; every datagram goes to ``deliver`` (MAVSDK)."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(self.address)
        except OSError as exc:
            sock.close()
            host, port = self.address
            if exc.errno == errno.EADDRINUSE:
                raise PortInUseError(
                    exc.errno, f"UDP port {port} on {host} is already in use by another process"
                ) from exc
            raise
        sock.settimeout(_RECV_TIMEOUT_S)
        self._sock, self._deliver = sock, deliver
        self._thread = threading.Thread(target=self._receive, name="mavlink-udp-rx", daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        sock, deliver = self._sock, self._deliver
        assert sock is not None and deliver is not None
        while not self._stop.is_set():
            try:
                data, address = sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return  # closed
            now = self._clock_s()
            self.datagrams_in += 1
            self._recent[address] = now
            self._first.setdefault(address, now)
            self.watch.on_datagram(address, now)
            for beat in heartbeats_in(data):
                self.watch.on_heartbeat(beat, address, now)
            if self.watch.is_intruder(address):
                self.dropped += 1  # a second autopilot's: the first's telemetry stays clean
                continue
            try:
                deliver(data)
            except Exception:  # MAVSDK destroyed meanwhile: the link is closing
                if self._stop.is_set():
                    return
                _log.exception("MAVSDK refused received bytes")

    def first_heard(self) -> dict[Address, float]:
        """Every address that sent to the link, with when it first did."""
        return dict(self._first)

    def last_heard_s(self, address: Address | None = None) -> float:
        """When ``address`` (default: the autopilot's) last sent anything; 0 if never."""
        address = address or self.watch.autopilot_address()
        return self._recent.get(address, 0.0) if address is not None else 0.0

    def send(self, data: bytes) -> None:
        """MAVSDK's bytes to the autopilot (before it is known: to whoever sent recently)."""
        sock = self._sock
        if sock is None:
            return
        target = self.watch.autopilot_address()
        if target is not None:
            targets = [target]
        else:
            now = self._clock_s()
            targets = [a for a, t in list(self._recent.items()) if now - t <= _RECENT_S]
        for address in targets:
            with contextlib.suppress(OSError):
                sock.sendto(data, address)
                self.datagrams_out += 1

    def close(self) -> None:
        """Stop receiving and close the socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2 * _RECV_TIMEOUT_S + 1.0)
        if self._sock is not None:
            self._sock.close()
        self._sock = None
