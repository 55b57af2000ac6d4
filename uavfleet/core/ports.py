"""Free ports on 127.0.0.1, for a whole fleet on one machine: the demo's processes, the tests'
and benchmarks' nodes, and third-party programs that cannot bind port 0 and report it.

The kernel picks each port (bind to port 0); the sockets are closed before the ports are used,
so another program could take one in between: a tiny race, acceptable on loopback.
"""

from __future__ import annotations

import socket


def free_ports(count: int, kind: int = socket.SOCK_STREAM) -> list[int]:
    """``count`` distinct ports the kernel reports free (``kind``: ``socket.SOCK_STREAM`` for
    TCP, ``socket.SOCK_DGRAM`` for UDP); all are held open until every one is chosen, so none is
    handed out twice."""
    socks: list[socket.socket] = []
    try:
        for _ in range(count):
            sock = socket.socket(socket.AF_INET, kind)
            socks.append(sock)
            sock.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for sock in socks:
            sock.close()


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """One port free right now (see :func:`free_ports`)."""
    return free_ports(1, kind)[0]
