"""A real mosquitto broker for tests: free loopback port, a config written per test, clean stop.

``MosquittoBroker(workdir)`` writes a config under ``workdir`` and runs
``/usr/sbin/mosquitto -c <conf>``; ``start()`` returns once the port accepts
connections. Optional password file (``mosquitto_passwd``) and TLS with a CA, a
server certificate and a client certificate made by the ``openssl`` command line.
``restart()`` brings it back on the same port.
"""

from __future__ import annotations

import getpass
import os
import shutil
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

MOSQUITTO = "/usr/sbin/mosquitto"


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listened on a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def mosquitto_available() -> bool:
    """Whether the mosquitto binary is installed."""
    return os.access(MOSQUITTO, os.X_OK)


@dataclass(frozen=True)
class TlsFiles:
    """PEM files of a test PKI: CA, server pair, client pair."""

    ca: Path
    server_cert: Path
    server_key: Path
    client_cert: Path
    client_key: Path


def make_test_pki(directory: Path) -> TlsFiles:
    """Create a CA and server/client certificates (server valid for IP 127.0.0.1)."""
    directory.mkdir(parents=True, exist_ok=True)
    d = directory

    def ossl(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True, timeout=60)

    ossl(
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-days",
        "2",
        "-keyout",
        str(d / "ca.key"),
        "-out",
        str(d / "ca.crt"),
        "-subj",
        "/CN=test-ca",
    )
    (d / "server.ext").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    for name, cn in (("server", "127.0.0.1"), ("client", "test-client")):
        ossl(
            "req",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-keyout",
            str(d / f"{name}.key"),
            "-out",
            str(d / f"{name}.csr"),
            "-subj",
            f"/CN={cn}",
        )
        extra = ["-extfile", str(d / "server.ext")] if name == "server" else []
        ossl(
            "x509",
            "-req",
            "-in",
            str(d / f"{name}.csr"),
            "-CA",
            str(d / "ca.crt"),
            "-CAkey",
            str(d / "ca.key"),
            "-CAcreateserial",
            "-days",
            "2",
            "-out",
            str(d / f"{name}.crt"),
            *extra,
        )
    return TlsFiles(
        d / "ca.crt", d / "server.crt", d / "server.key", d / "client.crt", d / "client.key"
    )


class MosquittoBroker:
    """One mosquitto process on 127.0.0.1 (see the module docstring)."""

    def __init__(
        self,
        workdir: Path,
        *,
        users: dict[str, str] | None = None,
        tls: TlsFiles | None = None,
        require_client_cert: bool = False,
        port: int | None = None,
        shipped_conf: Path | None = None,
    ) -> None:
        self.workdir = workdir
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.port = port if port is not None else free_tcp_port()
        self.users = users
        self.tls = tls
        self.require_client_cert = require_client_cert
        self.shipped_conf = shipped_conf
        self.log_path = workdir / "mosquitto.log"
        self.conf_path = workdir / "mosquitto.conf"
        self._proc: subprocess.Popen[bytes] | None = None
        self._write_config()

    def _passwd_file(self) -> Path:
        passwd = self.workdir / "passwd"
        passwd.write_text("")
        for user, password in (self.users or {}).items():
            subprocess.run(
                ["mosquitto_passwd", "-b", str(passwd), user, password],
                check=True,
                capture_output=True,
                timeout=30,
            )
        return passwd

    def _shipped_lines(self, conf: Path) -> list[str]:
        """A shipped config (configs/mosquitto/) as a user would install it, with this
        test's port, password file, the ACL beside the config, and the test's TLS files."""
        paths = {"password_file": self._passwd_file(), "acl_file": conf.parent / "siamfollow.acl"}
        if self.tls is not None:
            paths |= {
                "cafile": self.tls.ca,
                "certfile": self.tls.server_cert,
                "keyfile": self.tls.server_key,
            }
        out = []
        for raw in conf.read_text().splitlines():
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            key = line.split()[0]
            if key == "listener":
                out.append(f"listener {self.port} 127.0.0.1")
            elif key in paths:
                out.append(f"{key} {paths[key]}")
            else:
                out.append(line)
        return out

    def _write_config(self) -> None:
        lines = [
            f"listener {self.port} 127.0.0.1",
            "persistence false",
            "set_tcp_nodelay true",
            # run as whoever started it: as root, mosquitto would otherwise switch to the
            # "mosquitto" user, which cannot read the test's private temporary folders
            f"user {getpass.getuser()}",
            f"log_dest file {self.log_path}",
            "log_type error",
            "log_type warning",
            "log_type notice",
        ]
        if self.shipped_conf is not None:  # its own listener replaces the test's
            shipped = self._shipped_lines(self.shipped_conf)
            self.conf_path.write_text("\n".join(shipped + lines[1:]) + "\n")
            return
        if self.users:
            lines += ["allow_anonymous false", f"password_file {self._passwd_file()}"]
        else:
            lines.append("allow_anonymous true")
        if self.tls is not None:
            lines += [
                f"cafile {self.tls.ca}",
                f"certfile {self.tls.server_cert}",
                f"keyfile {self.tls.server_key}",
                f"require_certificate {'true' if self.require_client_cert else 'false'}",
            ]
        self.conf_path.write_text("\n".join(lines) + "\n")

    @property
    def running(self) -> bool:
        """Whether the broker process is alive."""
        return self._proc is not None and self._proc.poll() is None

    def start(self, timeout_s: float = 15.0) -> None:
        """Start the broker and wait until its port accepts connections."""
        if self.running:
            return
        self._proc = subprocess.Popen(
            [MOSQUITTO, "-c", str(self.conf_path)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                err = self._proc.stderr.read().decode(errors="replace") if self._proc.stderr else ""
                log = self.log_path.read_text() if self.log_path.exists() else ""
                raise RuntimeError(f"mosquitto exited ({self._proc.returncode}): {err}{log}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    return
            except OSError:
                time.sleep(0.02)
        self.stop()
        raise RuntimeError(f"mosquitto did not listen on port {self.port} in {timeout_s} s")

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the broker (SIGTERM, then SIGKILL) and wait for it to exit."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout_s)
        if proc.stderr is not None:
            proc.stderr.close()

    def restart(self, timeout_s: float = 15.0) -> None:
        """Stop, then start again on the same port (retrying while the port is busy)."""
        self.stop()
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.start(timeout_s=max(1.0, deadline - time.monotonic()))
                return
            except RuntimeError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def __enter__(self) -> MosquittoBroker:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


def have_tls_tools() -> bool:
    """Whether openssl and mosquitto_passwd are installed."""
    return shutil.which("openssl") is not None and shutil.which("mosquitto_passwd") is not None
