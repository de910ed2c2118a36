"""Periodic jobs on absolute deadlines, with achieved-rate statistics.

Each job keeps its own deadline ``t0 + k * period``; a late wake-up does not shift later
deadlines (no accumulated sleep drift). When a job falls more than a period behind, the
missed ticks are skipped and counted instead of sent in a burst.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["PeriodicScheduler", "RateStats"]


@dataclass(frozen=True)
class RateStats:
    """What a job achieved: runs, skipped ticks, rate since its start, worst lateness."""

    name: str
    target_hz: float
    runs: int
    skipped: int
    achieved_hz: float
    max_late_ms: float


class _Job:
    def __init__(self, name: str, rate_hz: float, callback: Callable[[], None], now: float):
        self.name = name
        self.callback = callback
        self.rate_hz = 0.0
        self.period_s = 0.0
        self.deadline = now
        self.runs = 0
        self.skipped = 0
        self.max_late_s = 0.0
        self.started_at = now
        self.set_rate(rate_hz, now)

    def set_rate(self, rate_hz: float, now: float) -> None:
        self.rate_hz = rate_hz
        self.period_s = 1.0 / rate_hz if rate_hz > 0.0 else 0.0
        self.deadline = now
        self.runs = 0
        self.skipped = 0
        self.max_late_s = 0.0
        self.started_at = now


class PeriodicScheduler:
    """Runs named callbacks at fixed rates on one thread until ``stop`` is set."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._jobs: dict[str, _Job] = {}
        self._lock = threading.Lock()
        self._wake = threading.Event()

    def add(self, name: str, rate_hz: float, callback: Callable[[], None]) -> None:
        """Add a job; a rate of 0 keeps it registered but idle."""
        with self._lock:
            self._jobs[name] = _Job(name, rate_hz, callback, self._clock())
        self._wake.set()

    def set_rate(self, name: str, rate_hz: float) -> None:
        """Change a job's rate (0 stops it); restarts its statistics."""
        with self._lock:
            self._jobs[name].set_rate(rate_hz, self._clock())
        self._wake.set()

    def rate(self, name: str) -> float:
        """A job's current rate in Hz."""
        with self._lock:
            return self._jobs[name].rate_hz

    def run_now(self, name: str) -> None:
        """Run a job once, out of schedule, on the caller's thread."""
        with self._lock:
            callback = self._jobs[name].callback
        callback()

    def stats(self) -> list[RateStats]:
        """Achieved rates of every job."""
        now = self._clock()
        with self._lock:
            return [
                RateStats(
                    name=j.name,
                    target_hz=j.rate_hz,
                    runs=j.runs,
                    skipped=j.skipped,
                    achieved_hz=j.runs / (now - j.started_at) if now > j.started_at else 0.0,
                    max_late_ms=j.max_late_s * 1000.0,
                )
                for j in self._jobs.values()
            ]

    def run(self, stop: threading.Event) -> None:
        """Run jobs until ``stop`` is set."""
        while not stop.is_set():
            now = self._clock()
            due: list[_Job] = []
            next_deadline = now + 0.1
            with self._lock:
                for job in self._jobs.values():
                    if job.period_s <= 0.0:
                        continue
                    if job.deadline <= now:
                        late = now - job.deadline
                        if late > job.period_s:
                            missed = int(late / job.period_s)
                            job.skipped += missed
                            job.deadline += missed * job.period_s
                        job.max_late_s = max(job.max_late_s, now - job.deadline)
                        job.deadline += job.period_s
                        job.runs += 1
                        due.append(job)
                    next_deadline = min(next_deadline, job.deadline)
            for job in due:
                job.callback()
            timeout = next_deadline - self._clock()
            if timeout > 0.0:
                self._wake.wait(timeout)
                self._wake.clear()
