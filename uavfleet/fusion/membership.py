"""Who is in the mesh: liveliness tokens plus authenticated messages make a member.

A liveliness token alone proves nothing (tokens are not signed); a vehicle is a member once its
token is present AND a message from it passed the mission's checks (its MAC, with a key) since it
was last lost. A message no newer than what it sent before that loss (a replay) does not count. A
member is lost when its token goes or when it has sent nothing for ``silence_s`` (a foreign token
on the same key expression would otherwise hide a vanished vehicle). See docs/zenoh.md.

Plain state and callbacks, no I/O: the :class:`~uavfleet.fusion.mesh.Mesh` owns one and feeds it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

log = logging.getLogger("uavfleet.fusion.mesh")  # the mesh's log lines keep their logger name


class Membership:
    """The member table of one node. ``on_admit``/``on_lose`` run before the callbacks."""

    def __init__(
        self,
        node: str,
        silence_s: float,
        *,
        on_admit: Callable[[int], None],
        on_lose: Callable[[int], None],
    ) -> None:
        self.node = node
        self.silence_s = silence_s
        self._on_admit = on_admit
        self._on_lose = on_lose
        self.members: set[int] = set()
        self.tokens: set[int] = set()
        self._heard: set[int] = set()
        self._heard_at: dict[int, float] = {}
        self._newest: dict[int, int] = {}
        self._floor: dict[int, int] = {}
        self.daemons: set[str] = set()
        """The map-sharing daemons (other observer nodes) whose liveliness token is present."""
        self.lost_callbacks: list[Callable[[int], None]] = []
        self.joined_callbacks: list[Callable[[int], None]] = []

    def token(self, vid: int, alive: bool) -> bool:
        """``vid``'s liveliness token appeared or went; True if it is a new one (the node then
        pushes its snapshot: signed, it lets that vehicle hear us, and it is anti-entropy for
        what the vehicle missed)."""
        if alive:
            new = vid not in self.tokens
            self.tokens.add(vid)
            self.admit(vid)
            return new
        self.tokens.discard(vid)
        self.lose(vid, "token gone")
        return False

    def daemon(self, node: str, alive: bool) -> bool:
        """A daemon's token appeared or went; True if it is a new one (push the snapshot)."""
        if alive and node not in self.daemons:
            self.daemons.add(node)
            return True
        if not alive:
            self.daemons.discard(node)
        return False

    def heard(self, vid: int, seq: int) -> None:
        """An accepted message from vehicle ``vid``: it may make that vehicle a member."""
        self._newest[vid] = max(self._newest.get(vid, -1), seq)
        if seq > self._floor.get(vid, -1):
            self._heard.add(vid)
            self._heard_at[vid] = time.monotonic()
            self.admit(vid)

    def admit(self, vid: int) -> None:
        if vid in self.members or vid not in self.tokens or vid not in self._heard:
            return
        self.members.add(vid)
        self._on_admit(vid)
        for cb in self.joined_callbacks:
            cb(vid)

    def lose(self, vid: int, why: str) -> None:
        """Forget that ``vid`` was heard: it must send something newer to be a member again."""
        self._heard.discard(vid)
        self._floor[vid] = self._newest.get(vid, -1)
        if vid not in self.members:
            return
        self.members.discard(vid)
        self._on_lose(vid)
        log.info("mesh member lost", extra={"event": {"peer": vid, "node": self.node, "why": why}})
        for cb in self.lost_callbacks:
            cb(vid)

    def lapse_silent(self) -> None:
        """Lose every member that has sent nothing for ``silence_s``."""
        now = time.monotonic()
        for vid in sorted(self.members):
            if now - self._heard_at.get(vid, now) > self.silence_s:
                self.lose(vid, "silent")
