"""The facade's ONE command policy: send, retry, and decide whether a command took effect.

A lossy link eats commands and acknowledgements alike, so every COMMAND_LONG goes through
:meth:`Commander.run`: it is (re)sent with a rising ``confirmation`` until an ACK comes, within
``attempts`` sends and ``deadline_s``. What the command should do to the vehicle (``effect``, a
telemetry predicate) decides the rest:

- shown before the first send: nothing is sent (``ALREADY``);
- shown when every copy went unanswered: one was carried out and only its ACK was lost
  (``TOOK_EFFECT``);
- a resend refused (a take-off resent while climbing is refused as "already flying") but the
  effect shows within the link timeout: ``TOOK_EFFECT``;
- accepted, and with ``confirm`` the effect must show within ``confirm_timeout_s`` or the
  command is sent again.

A refusal otherwise is final (:class:`CommandError`); no answer at all is :class:`CommandTimeout`
(or :class:`ConnectionTimeout` when the vehicle accepted but never showed the effect). The
request/answer protocols (fence items, parameters) resend through :meth:`Commander.exchange` under
the same policy. Callers ask once; nothing above the facade retries.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import time
from collections.abc import Callable

from uavfleet.mavlink.codec import Message, dialect
from uavfleet.mavlink.errors import CommandError, CommandTimeout, ConnectionTimeout, MavlinkError
from uavfleet.mavlink.feed import TelemetryFeed
from uavfleet.mavlink.link import MavlinkLink
from uavfleet.mavlink.telemetry import Telemetry

log = logging.getLogger(__name__)


class Outcome(enum.Enum):
    """How a command ended well."""

    ACCEPTED = "accepted"
    """The vehicle acknowledged it (and, when confirmed, telemetry shows its effect)."""
    TOOK_EFFECT = "took-effect"
    """Its acknowledgement was lost or a resend refused, but telemetry shows its effect."""
    ALREADY = "already"
    """Telemetry showed the effect before anything was sent."""


@dataclasses.dataclass(frozen=True, slots=True)
class CommandResult:
    """What :meth:`Commander.run` returns for a command that did what it should."""

    command: str
    outcome: Outcome
    attempts: int
    """Copies sent (0 for ``ALREADY``)."""
    elapsed_s: float


@dataclasses.dataclass(frozen=True, slots=True)
class RetryPolicy:
    """How hard the facade tries: the one place retries are configured."""

    ack_timeout_s: float = 1.0
    """Wait for a COMMAND_ACK before sending again."""
    attempts: int | None = 3
    """Copies to send at most (None: as many as ``deadline_s`` allows)."""
    confirm_timeout_s: float = 3.0
    """An accepted command's effect must show within this long."""
    deadline_s: float = math.inf
    """The whole command, every attempt and confirmation included."""


class Commander:
    """Sends commands to one vehicle under one :class:`RetryPolicy`."""

    def __init__(
        self,
        link: MavlinkLink,
        feed: TelemetryFeed,
        target: Callable[[str], int],
        component: int,
        policy: RetryPolicy,
    ) -> None:
        self.link = link
        self.feed = feed
        self.require = target
        """``require(operation)``: the vehicle's system id, or :class:`MavlinkError` before one
        is heard."""
        self.component = component
        self.policy = policy

    def fire(self, command: int, *params: float) -> None:
        """Send a COMMAND_LONG without waiting for its ACK (best-effort requests)."""
        try:
            target = self.require("fire")
        except MavlinkError:
            return
        self._send(target, command, 0, params)

    def _send(
        self, target: int, command: int, confirmation: int, params: tuple[float, ...]
    ) -> None:
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.link.send(
            self.link.mav.command_long_encode(
                target, self.component, command, min(confirmation, 255), *p
            )
        )

    async def run(
        self,
        name: str,
        command: int,
        *params: float,
        effect: Callable[[Telemetry], bool] | None = None,
        confirm: bool = False,
    ) -> CommandResult:
        """Send ``command`` until it is answered and, with ``confirm``, shown done (see the
        module docstring). Raises :class:`CommandError`, :class:`CommandTimeout` or
        :class:`ConnectionTimeout`."""
        target = self.require(name)
        policy, t0 = self.policy, time.monotonic()
        deadline = t0 + policy.deadline_s
        if effect is not None and effect(self.feed.latest):
            return CommandResult(name, Outcome.ALREADY, 0, 0.0)
        sent, unconfirmed = 0, False
        while (policy.attempts is None or sent < policy.attempts) and time.monotonic() < deadline:
            self._send(target, command, sent, params)
            sent += 1
            ack = await self._ack(
                target, command, min(policy.ack_timeout_s, deadline - time.monotonic())
            )
            if ack is None:
                log.debug("no ack", extra={"event": {"command": name, "attempt": sent}})
                continue
            if ack.result != dialect.MAV_RESULT_ACCEPTED:
                if sent > 1 and effect is not None and await self._shows(effect):
                    log.info("%s: resend refused, but the first copy took effect", name)
                    return self._result(name, Outcome.TOOK_EFFECT, sent, t0)
                raise CommandError(name, int(ack.result))
            if not confirm or effect is None or await self._shows(effect, policy.confirm_timeout_s):
                return self._result(name, Outcome.ACCEPTED, sent, t0)
            unconfirmed = True
        if effect is not None and effect(self.feed.latest):
            return self._result(name, Outcome.TOOK_EFFECT, sent, t0)
        if unconfirmed:
            raise ConnectionTimeout(
                f"{name}: accepted but not confirmed within {policy.confirm_timeout_s:g} s "
                f"(after {sent} attempt(s))"
            )
        raise CommandTimeout(name, sent)

    async def exchange(
        self, send: Message, want: str, match: Callable[[Message], bool], what: str
    ) -> Message:
        """The request/answer protocols (mission items, parameters) under the same policy: send
        ``send`` until a ``want`` message (types joined by ``|``) that ``match`` accepts comes
        back, one ``ack_timeout_s`` per copy, ``attempts`` copies (10 when unbounded)."""
        kinds = want.split("|")
        attempts = self.policy.attempts or 10
        for _ in range(attempts):
            self.link.send(send)
            try:
                return await self.link.wait_for(
                    lambda m: m.get_type() in kinds and match(m),
                    timeout_s=self.policy.ack_timeout_s,
                )
            except ConnectionTimeout:
                continue
        raise ConnectionTimeout(f"{what}: no answer after {attempts} attempt(s)")

    async def _ack(self, target: int, command: int, timeout_s: float) -> Message | None:
        """The COMMAND_ACK for ``command`` (IN_PROGRESS extends the wait); None if none came."""
        me = self.link.source_system

        def is_ack(m: Message) -> bool:
            return (
                m.get_type() == "COMMAND_ACK"
                and m.command == command
                and m.get_srcSystem() == target
                and getattr(m, "target_system", 0) in (0, me)
            )

        try:
            ack = await self.link.wait_for(is_ack, timeout_s=max(0.05, timeout_s))
            while ack.result == dialect.MAV_RESULT_IN_PROGRESS:
                ack = await self.link.wait_for(is_ack, timeout_s=self.feed.link_timeout_s)
        except ConnectionTimeout:
            return None
        return ack

    async def _shows(
        self, effect: Callable[[Telemetry], bool], within_s: float | None = None
    ) -> bool:
        """Whether telemetry shows ``effect`` within ``within_s`` (default: the link timeout)."""
        try:
            await self.feed.wait_for(
                effect,
                what="effect",
                timeout_s=self.feed.link_timeout_s if within_s is None else within_s,
                silence_ok=True,
            )
        except ConnectionTimeout:
            return False
        return True

    @staticmethod
    def _result(name: str, outcome: Outcome, sent: int, t0: float) -> CommandResult:
        return CommandResult(name, outcome, sent, round(time.monotonic() - t0, 4))
