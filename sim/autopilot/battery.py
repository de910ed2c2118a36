"""A LiPo battery that drains with the current the vehicle draws."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Battery", "BatteryState"]

_CELL_FULL_V = 4.2
_CELL_EMPTY_V = 3.5
_INTERNAL_RESISTANCE_OHM = 0.015


@dataclass(frozen=True)
class BatteryState:
    """Battery readings: pack voltage, current, charge used and remaining fraction."""

    voltage_v: float
    cell_voltage_v: float
    current_a: float
    consumed_mah: float
    remaining_frac: float


class Battery:
    """Coulomb-counting battery model with a linear open-circuit voltage curve."""

    def __init__(self, capacity_mah: float, cells: int, hover_current_a: float) -> None:
        self._capacity_mah = capacity_mah
        self._cells = cells
        self._hover_current_a = hover_current_a
        self._consumed_mah = 0.0
        self._current_a = 0.3

    def drain(self, dt_s: float, full_drain_s: float, min_frac: float) -> None:
        """Extra drain, as PX4 SITL's SIM_BAT_DRAIN: a full pack in ``full_drain_s``
        seconds, never below ``min_frac`` remaining."""
        floor_mah = self._capacity_mah * (1.0 - min_frac)
        step_mah = self._capacity_mah * dt_s / full_drain_s
        self._consumed_mah = max(self._consumed_mah, min(floor_mah, self._consumed_mah + step_mah))

    def step(self, dt_s: float, motors_on: bool, in_air: bool, speed_m_s: float) -> None:
        """Draw current for ``dt_s`` seconds in the given flight condition."""
        if not motors_on:
            current = 0.3
        elif not in_air:
            current = 0.15 * self._hover_current_a
        else:
            current = self._hover_current_a * (1.0 + 0.02 * speed_m_s * speed_m_s)
        self._current_a = current
        self._consumed_mah = min(
            self._capacity_mah, self._consumed_mah + current * dt_s * 1000.0 / 3600.0
        )

    def state(self) -> BatteryState:
        """The current readings."""
        remaining = max(0.0, 1.0 - self._consumed_mah / self._capacity_mah)
        cell_ocv = _CELL_EMPTY_V + (_CELL_FULL_V - _CELL_EMPTY_V) * remaining
        cell_v = cell_ocv - self._current_a * _INTERNAL_RESISTANCE_OHM
        return BatteryState(
            voltage_v=cell_v * self._cells,
            cell_voltage_v=cell_v,
            current_a=self._current_a,
            consumed_mah=self._consumed_mah,
            remaining_frac=remaining,
        )
