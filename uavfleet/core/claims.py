"""The next-cell claim: the agents of one fleet choose in a fixed order, and each claims the cell
its move enters, so no two of them head for the same cell. The runtime applies it to a fleet's
rows (the mesh's next-cell claim does it in flight), and training rollouts can fly under it too
(``TrainConfig.claims``), so a policy learns in the conditions it flies in."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from uavfleet.core.grid import ACTION_DELTAS


def claim_in_order(
    scores: npt.NDArray[np.float64], obs: npt.NDArray[np.float32]
) -> npt.NDArray[np.int64]:
    """Row by row, the best-scored legal action whose target cell no earlier row has claimed.

    WAIT claims nothing: a UAV that stays holds its cell only while its teammates see it, and
    the action masks already keep them out of it then. Claiming it too would let a UAV that is
    lost (it can only wait) block its cell for good after its liveliness lapsed, and a UAV done at
    the base block that shared cell, which the mesh's claim does neither of in flight."""
    width = obs.shape[-1]
    here = np.argmax(obs[:, 1].reshape(len(obs), -1), axis=1)
    claimed: set[tuple[int, int]] = set()
    out = np.zeros(len(scores), dtype=np.int64)
    for i in range(len(scores)):
        r, c = divmod(int(here[i]), width)
        for action in np.argsort(-scores[i], kind="stable"):
            if not np.isfinite(scores[i, action]):
                break
            target = (r + int(ACTION_DELTAS[action][0]), c + int(ACTION_DELTAS[action][1]))
            if action == 0:
                break  # out[i] is WAIT already
            if target not in claimed:
                out[i] = action
                claimed.add(target)
                break
    return out
