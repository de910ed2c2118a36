"""Fixtures for the app's tests: a real mosquitto broker on a free loopback port.

A missing broker fails the test that needs it, with the command that installs it: the
safety tests with an MQTT operator must never be skipped into a green run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.follow.mosquitto import (
    MosquittoBroker,
    TlsFiles,
    have_tls_tools,
    make_test_pki,
    mosquitto_available,
)

_MISSING_BROKER = (
    "mosquitto is not installed: this test needs a real broker. Install it with "
    "`apt-get update && apt-get install -y mosquitto` (as .ci/run does), then run the tests again."
)


@pytest.fixture
def mosquitto(tmp_path: Path) -> Iterator[MosquittoBroker]:
    """An anonymous mosquitto on its own port, stopped after the test."""
    if not mosquitto_available():
        pytest.fail(_MISSING_BROKER, pytrace=False)
    with MosquittoBroker(tmp_path / "mosquitto") as broker:
        yield broker


@pytest.fixture
def mosquitto_factory(tmp_path: Path) -> Iterator[Callable[..., MosquittoBroker]]:
    """Start brokers with custom options (users, TLS); all are stopped after the test."""
    if not mosquitto_available():
        pytest.fail(_MISSING_BROKER, pytrace=False)
    brokers: list[MosquittoBroker] = []

    def start(**options: Any) -> MosquittoBroker:
        broker = MosquittoBroker(tmp_path / f"mosquitto{len(brokers)}", **options)
        brokers.append(broker)
        broker.start()
        return broker

    yield start
    for broker in brokers:
        broker.stop()


@pytest.fixture(scope="session")
def test_pki(tmp_path_factory: pytest.TempPathFactory) -> TlsFiles:
    """A CA with server and client certificates, made once per test session."""
    if not have_tls_tools():
        pytest.fail(
            "openssl or mosquitto_passwd missing: install them with "
            "`apt-get install -y openssl mosquitto` (as .ci/run does)",
            pytrace=False,
        )
    return make_test_pki(tmp_path_factory.mktemp("pki"))
