"""The mock vehicle's physics: a point mass in a local east/north/up frame, and a battery.

Deliberately simple and stable: the controller commands a velocity toward the target, limited by
the cruise speed (horizontal) or climb/descent rate (vertical), by ``sqrt(2 * 0.8 a * d)`` so it
brakes in time, and by ``d / dt`` so one step never overshoots; the velocity then changes by at most
``accel * dt``. Within a centimetre and nearly at rest the point snaps onto its target.
No pymavlink, no I/O: :mod:`sim.mock_vehicle.vehicle` drives it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Largest physics step (simulated seconds); longer intervals are integrated in sub-steps.
MAX_STEP_S = 0.05
_SNAP_M = 0.01
_SNAP_SPEED_M_S = 0.2
GRAVITY_M_S2 = 9.80665
#: Plan braking at this fraction of the acceleration limit, so the lag of a discrete step (the
#: velocity follows its command one step late) never needs more than the limit: no overshoot.
_BRAKE = 0.8


@dataclass(slots=True)
class PointMass:
    """Position (m) and velocity (m/s) east, north, up of home; ``up_m`` never below 0."""

    east_m: float = 0.0
    north_m: float = 0.0
    up_m: float = 0.0
    ve: float = 0.0
    vn: float = 0.0
    vu: float = 0.0
    #: Horizontal acceleration of the last step (m/s^2), for the reported attitude.
    ae: float = 0.0
    an: float = 0.0

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.ve, self.vn)

    def step(
        self,
        dt: float,
        target: tuple[float, float, float],
        *,
        speed_m_s: float,
        climb_m_s: float,
        descent_m_s: float,
        accel_m_s2: float,
    ) -> float:
        """Advance ``dt`` s toward ``target`` (east, north, up); returns the distance flown."""
        x0, y0, z0 = self.east_m, self.north_m, self.up_m
        # Horizontal: a speed-limited, braking velocity command along the line to the target.
        de, dn = target[0] - self.east_m, target[1] - self.north_m
        dist = math.hypot(de, dn)
        if dist > 1e-9:
            want = min(speed_m_s, math.sqrt(2.0 * _BRAKE * accel_m_s2 * dist), dist / dt)
            we, wn = de / dist * want, dn / dist * want
        else:
            we = wn = 0.0
        dve, dvn = we - self.ve, wn - self.vn
        dv = math.hypot(dve, dvn)
        limit = accel_m_s2 * dt
        if dv > limit:
            dve, dvn = dve / dv * limit, dvn / dv * limit
        self.ve += dve
        self.vn += dvn
        self.ae, self.an = dve / dt, dvn / dt
        self.east_m += self.ve * dt
        self.north_m += self.vn * dt
        # Vertical: the same, with separate climb and descent limits.
        dz = target[2] - self.up_m
        rate = climb_m_s if dz > 0 else descent_m_s
        brake_z = math.sqrt(2.0 * _BRAKE * accel_m_s2 * abs(dz))
        want_z = math.copysign(min(rate, brake_z, abs(dz) / dt), dz)
        dvu = max(-limit, min(limit, want_z - self.vu))
        self.vu += dvu
        self.up_m += self.vu * dt
        if self.up_m <= 0.0:
            self.up_m = 0.0
            self.vu = max(0.0, self.vu)
        self._snap(target)
        return math.dist((x0, y0, z0), (self.east_m, self.north_m, self.up_m))

    def _snap(self, target: tuple[float, float, float]) -> None:
        if (
            math.hypot(target[0] - self.east_m, target[1] - self.north_m) < _SNAP_M
            and self.speed_m_s < _SNAP_SPEED_M_S
        ):
            self.east_m, self.north_m, self.ve, self.vn = target[0], target[1], 0.0, 0.0
        if abs(target[2] - self.up_m) < _SNAP_M and abs(self.vu) < _SNAP_SPEED_M_S:
            self.up_m, self.vu = max(0.0, target[2]), 0.0

    def stop_on_ground(self) -> None:
        """Motors off: on the ground, at rest."""
        self.up_m = 0.0
        self.ve = self.vn = self.vu = self.ae = self.an = 0.0


@dataclass(slots=True)
class BatteryModel:
    """State of charge (percent) drained per second while armed and per metre flown; a 4S LiPo
    voltage curve, linear between ``empty_v`` and ``full_v``."""

    remaining_pct: float = 100.0
    drain_pct_per_s: float = 0.05
    drain_pct_per_m: float = 0.005
    full_v: float = 16.8
    empty_v: float = 13.6
    capacity_mah: float = 5200.0

    def drain(self, dt: float, metres: float, armed: bool) -> None:
        if armed:
            used = self.drain_pct_per_s * dt + self.drain_pct_per_m * metres
            self.remaining_pct = max(0.0, self.remaining_pct - used)

    @property
    def voltage_v(self) -> float:
        return self.empty_v + (self.full_v - self.empty_v) * self.remaining_pct / 100.0

    @property
    def consumed_mah(self) -> float:
        return self.capacity_mah * (100.0 - self.remaining_pct) / 100.0
