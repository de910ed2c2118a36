"""The fault matrix (tests/follow/faults.py): each fault injected into a closed-loop sim
flight with the real MAVSDK core, the sim vehicle process and a real mosquitto. Safe means:
no motion commanded after the fault beyond the fault's bound, the safe state reached
within it (HOLD, or for the recorder the published fault with the flight going on), the
reason in the retained state, and the recording readable up to the fault.

bench/fault_matrix.py flies every fault and prints the table (docs/safety.md)."""

from __future__ import annotations

import asyncio
import re
import signal
from pathlib import Path

import pytest

from tests.follow.faults import FAULTS, fly_with_fault
from tests.follow.mosquitto import MosquittoBroker

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(180)]


@pytest.mark.parametrize("name", list(FAULTS))
def test_fault_is_safe_within_its_bound(
    name: str, mosquitto: MosquittoBroker, tmp_path: Path
) -> None:
    fault = FAULTS[name]
    outcome = asyncio.run(fly_with_fault(fault, mosquitto, tmp_path))
    print(outcome)
    assert outcome.safe_s is not None, f"{name}: never reached its safe state"
    assert outcome.safe_s <= fault.max_safe_s, outcome
    if fault.max_exit_s is not None:
        assert outcome.exit_s is not None and outcome.exit_s <= fault.max_exit_s, outcome
    if fault.before_flight:  # refused before any take-off, in one line naming both
        assert outcome.state_published == "exit 2", outcome
        both = r"two autopilots claim system 1 component 1: 127\.0\.0\.1:\d+ and 127\.0\.0\.1:\d+"
        assert re.search(both, outcome.reason_published), outcome
        assert outcome.motion_after_safe == 0, outcome  # no arm, no take-off
        return
    if fault.process_signal is not None:  # judged at the vehicle and in what was left
        assert outcome.stop_s is not None and outcome.stop_s <= 1.0, outcome
        assert outcome.motion_after_safe == 0, outcome
        assert outcome.recording_intact, outcome
        if fault.vehicle_gone:  # nobody left to hold; the app ends promptly all the same
            assert "recording complete=True" in outcome.notes, outcome
            assert "exit 0" in outcome.notes or "exit 1" in outcome.notes, outcome
        elif fault.process_signal in (signal.SIGTERM, signal.SIGINT):
            signal_name = signal.Signals(fault.process_signal).name
            assert "exit 0" in outcome.notes and "'HOLD'" in outcome.notes, outcome
            assert "recording complete=True" in outcome.notes, outcome
            assert outcome.state_published == "TRACKING", outcome  # the final state
            assert outcome.reason_published.startswith(f"shutdown: signal {signal_name}"), outcome
        else:  # the broker's last will says the app is gone; the autopilot took over
            assert outcome.state_published == "availability offline", outcome
            assert "recording complete=False" in outcome.notes, outcome
        return
    if not fault.flight_goes_on:
        assert outcome.stop_s is not None and outcome.stop_s <= fault.max_stop_s, outcome
        assert outcome.motion_after_safe == 0, outcome
        assert outcome.state_published == "HOLD", outcome
        assert outcome.reason_published, outcome
    else:
        assert outcome.state_published == "FOLLOWING", outcome
    assert outcome.recording_intact, outcome
    assert "RE-ARMED" not in outcome.notes, outcome
    if name.startswith(("battery", "pilot")):  # yields: never fights the autopilot's mode
        assert "modes commanded by the app after: 0" in outcome.notes, outcome
