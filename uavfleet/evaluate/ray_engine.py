"""Scenario chunks as Ray tasks: the same chunks, the same seeds, so the same rows as locally.

A chunk is a pure function of its task (scenarios, seeds, method), which is what makes the
engine a free choice: Ray only decides where each chunk runs. The workers import uavfleet, so on
a cluster every node needs it installed (the driver's code is not shipped).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from uavfleet.core.errors import UavfleetError
from uavfleet.ray_cluster import ray_session

T = TypeVar("T")


def run_on_ray(
    fn: Callable[[T], Any],
    tasks: Sequence[T],
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[Any]:
    """``[fn(t) for t in tasks]``, each call a Ray task; ``progress(i)`` as task ``i`` ends."""
    with ray_session(address, num_cpus) as ray:
        remote = ray.remote(num_cpus=1)(fn)
        refs = [remote.remote(t) for t in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(tasks)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    results[index[ref]] = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    # our own errors keep their one-line message; anything else is a bug
                    if isinstance(exc.cause, UavfleetError):
                        raise exc.cause from None
                    raise
                if progress:
                    progress(index[ref])
        return results
