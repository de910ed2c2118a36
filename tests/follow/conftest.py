"""Fixtures for the app's tests: a real mosquitto broker on a free loopback port."""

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


@pytest.fixture
def mosquitto(tmp_path: Path) -> Iterator[MosquittoBroker]:
    """An anonymous mosquitto on its own port, stopped after the test."""
    if not mosquitto_available():
        pytest.skip("mosquitto is not installed")
    with MosquittoBroker(tmp_path / "mosquitto") as broker:
        yield broker


@pytest.fixture
def mosquitto_factory(tmp_path: Path) -> Iterator[Callable[..., MosquittoBroker]]:
    """Start brokers with custom options (users, TLS); all are stopped after the test."""
    if not mosquitto_available():
        pytest.skip("mosquitto is not installed")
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
        pytest.skip("openssl or mosquitto_passwd missing")
    return make_test_pki(tmp_path_factory.mktemp("pki"))
