"""Fault injection: the schedule (:class:`Faults`) and the link that applies it.

Times in :class:`Faults` are simulated seconds since the vehicle started; the added latency is
wall time. The timed faults that change the vehicle itself (GPS loss, battery failsafe, crash) are
acted on by :mod:`sim.mock_vehicle.copter`; the link faults (loss, latency, outages, and the crash's
silence) by :class:`FaultyLink`.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.mock_vehicle.errors import MockVehicleError
from uavfleet.mavlink.link import MavlinkLink, Message

#: Delayed messages in flight at most; beyond this they are dropped (and counted).
_MAX_PENDING_DELAYED = 10_000


@dataclass(frozen=True, slots=True)
class Faults:
    """Fault injection. Times are simulated seconds since the vehicle started."""

    loss_in: float = 0.0
    """Probability that a message TO the vehicle is dropped."""
    loss_out: float = 0.0
    """Probability that a message FROM the vehicle is dropped."""
    latency_ms: float = 0.0
    """Added one-way delay (wall-clock milliseconds), applied in both directions."""
    outages: tuple[tuple[float, float], ...] = ()
    """(start_s, duration_s) windows in which the link is silent both ways."""
    gps_loss: tuple[float, float | None] | None = None
    """(start_s, duration_s or None for good): no fix; airborne, it lands (EKF failsafe)."""
    battery_failsafe_at: float | None = None
    """Trigger the low-battery failsafe (RTL) at this time, whatever the charge."""
    crash_at: float | None = None
    """From this time on the vehicle neither sends nor answers anything."""

    def __post_init__(self) -> None:
        for name in ("loss_in", "loss_out"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise MockVehicleError(f"{name} must be a probability in [0, 1], got {p}")
        if self.latency_ms < 0:
            raise MockVehicleError(f"latency_ms must be >= 0, got {self.latency_ms}")
        for start, duration in self.outages:
            if start < 0 or duration <= 0:
                raise MockVehicleError(f"outage {start}:{duration}: need start >= 0, duration > 0")
        if self.gps_loss is not None:
            gps_start, gps_duration = self.gps_loss
            if gps_start < 0 or (gps_duration is not None and gps_duration <= 0):
                raise MockVehicleError(
                    f"gps loss {gps_start}:{gps_duration}: need start >= 0, duration > 0"
                )
        for name in ("battery_failsafe_at", "crash_at"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise MockVehicleError(f"{name} must be >= 0, got {value}")

    def in_outage(self, t_s: float) -> bool:
        return any(start <= t_s < start + duration for start, duration in self.outages)

    def gps_lost(self, t_s: float) -> bool:
        if self.gps_loss is None:
            return False
        start, duration = self.gps_loss
        return t_s >= start and (duration is None or t_s < start + duration)


class FaultyLink:
    """A MAVLink link seen through the link faults: loss each way, added latency, and silence
    while ``blocked()`` (an outage, or after the crash). Drops are counted in ``counters``
    (``dropped_in``, ``dropped_out``); nothing delayed fires once ``stopped()``."""

    def __init__(
        self,
        link: MavlinkLink,
        faults: Faults,
        rng: np.random.Generator,
        counters: dict[str, int],
        *,
        blocked: Callable[[], bool],
        stopped: Callable[[], bool],
    ) -> None:
        self.link = link
        self._faults = faults
        self._rng = rng
        self._counters = counters
        self._blocked = blocked
        self._stopped = stopped
        self._pending: set[asyncio.TimerHandle] = set()

    def receive(self, msg: Message, deliver: Callable[[Message], None]) -> None:
        """Pass one incoming message to ``deliver`` unless a fault eats it (or late)."""
        faults = self._faults
        if self._dropped(faults.loss_in, "dropped_in"):
            return
        if faults.latency_ms > 0:
            self._later(faults.latency_ms / 1000.0, deliver, msg)
        else:
            deliver(msg)

    def send(self, msg: Message) -> None:
        """Send one message unless a fault eats it (or late)."""
        faults = self._faults
        if self._dropped(faults.loss_out, "dropped_out"):
            return
        if faults.latency_ms > 0:
            # Pack now so the frame carries the sequence number of its sending time.
            data = self.link.encode(msg)
            self._later(faults.latency_ms / 1000.0, self.link.send_bytes, data)
        else:
            self.link.send(msg)

    def _dropped(self, loss: float, counter: str) -> bool:
        """Silenced, or lost with probability ``loss`` (no draw when silenced or lossless)."""
        if self._blocked() or (loss > 0 and self._rng.random() < loss):
            self._counters[counter] += 1
            return True
        return False

    def cancel_pending(self) -> None:
        """Drop every delayed message still in flight."""
        for handle in self._pending:
            handle.cancel()
        self._pending.clear()

    def _later(self, delay_s: float, fn: Callable[[Any], Any], arg: Any) -> None:
        if len(self._pending) >= _MAX_PENDING_DELAYED:
            self._counters["dropped_out"] += 1
            return
        handle: asyncio.TimerHandle

        def fire() -> None:
            self._pending.discard(handle)
            if not self._stopped():
                fn(arg)

        handle = asyncio.get_running_loop().call_later(delay_s, fire)
        self._pending.add(handle)
