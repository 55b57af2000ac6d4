"""FieldNet: a size-agnostic actor/critic that plans on the observation before it decides.

In the manner of Value Iteration Networks (Tamar, Wu, Thomas, Levine and Abbeel, "Value
Iteration Networks", NeurIPS 2016), the module holds a fixed planning step: a masked wavefront
(repeated 4-neighbour minimum over free cells, +1 per step, until nothing changes) computes, with
no gradients, geodesic distance fields from the agent's four neighbour cells and from its
teammates, all as channels of one tensor. From them it reads, per action, how far the nearest
unexplored cell is, and the nearest unexplored cell that is closer to this agent than to any
teammate (its Voronoi share, which is what the greedy planner's target claims approximate).
Those per-action numbers, a small egocentric crop (padded with obstacles) through two convs,
and a few pooled numbers go through an MLP to the logits (or to a value).

Nothing in it depends on the grid's size or the fleet's: the fields are computed on the area's
own ``[B, 7, H, W]``, the crop has a fixed size, and every pooled number is a fraction or a
clamped distance. Scriptable with ``torch.jit.script`` (no ``from __future__ import
annotations`` here: TorchScript reads the buffers' class annotations as real types).
"""

import numpy as np
import torch
from torch import Tensor, nn

#: Per-action numbers (x 5 actions) and pooled numbers (see :meth:`FieldNet.inputs`).
ACTION_FEATURES = 8
POOLED_FEATURES = 7
#: Rows planned at once: torch's cummin costs 2-3x more per element on batches of a few hundred
#: rows than on 64 (one core, torch 2.13), so a training batch is planned in slices.
PLAN_CHUNK = 64
#: Channels of the egocentric crop: obstacle, teammates, explored, visitation, unexplored, mine,
#: teammate distance (clamped).
CROP_CHANNELS = 7


def _init(layer: nn.Linear | nn.Conv2d, gain: float = float(np.sqrt(2))) -> nn.Linear | nn.Conv2d:
    nn.init.orthogonal_(layer.weight, gain)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)
    return layer


def wavefront(sources: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
    """Geodesic 4-neighbour distances ``float32 [B, K, H, W]`` from the cells of each source
    channel ``sources bool [B, K, H, W]`` through ``free bool [B, 1, H, W]``; cells it cannot
    reach (and obstacles) hold ``H * W`` (more than any path).

    The wavefront's fixed point, reached in a few half-rounds rather than one step per cell of
    distance: a half-round sweeps every row west to east and back with a running minimum
    (``cummin``) of ``d[k] - k`` that cannot cross an obstacle, because every run of free cells
    and every obstacle cell sits in its own segment, offset by ``pen`` so that an earlier segment
    never wins. Two sweeps give each row's exact 1-D distance transform, so a half-round is
    idempotent. The state is then transposed, and the next half-round sweeps the columns as rows
    (``cummin`` along the last axis costs half what it costs along the rows' axis, more than the
    copy). A half-round that changes nothing after the other axis's means a fixed point of both.
    A half-round carries a distance along any straight run, so the half-rounds needed are the
    turns of the longest shortest path, not its length."""
    h, w = sources.shape[-2], sources.shape[-1]
    big = float(h * w)
    obst = (~free).float()
    obst_t = obst.transpose(2, 3).contiguous()
    pen = float(h * w + max(h, w) + 1)
    # Offsets (segment * pen + index) along rows, and along columns in the transposed layout;
    # float32 is exact here (below 2**24 up to about 200x200 cells).
    off_r = (2 * obst.cumsum(3) - obst) * pen + torch.arange(w, dtype=torch.float32)
    off_c = (2 * obst_t.cumsum(3) - obst_t) * pen + torch.arange(h, dtype=torch.float32)
    off2_r, off2_c = 2 * off_r, 2 * off_c
    d = torch.where(sources & free, 0.0, big)
    rows = True
    for step in range(2 * h * w):
        off, off2 = (off_r, off2_r) if rows else (off_c, off2_c)
        # West to east, then back: the running minimum includes each cell's own value, so it
        # never needs a minimum with the state.
        e = torch.cummin(d - off, 3)[0] + off2
        e = torch.cummin(e.flip(3), 3)[0].flip(3) - off
        if step > 0 and torch.equal(e, d):
            break
        d = e.transpose(2, 3).contiguous()
        rows = not rows
    return d if rows else d.transpose(2, 3).contiguous()


class FieldNet(nn.Module):
    """``[B, 7, H, W] -> [B, out]`` for any H, W; see the module docstring."""

    fill: Tensor
    far: Tensor
    offsets: Tensor
    grid_planes: Tensor
    read_planes: Tensor
    cand: Tensor

    def __init__(
        self,
        out: int,
        *,
        crop: int = 11,
        conv_channels: tuple[int, int] = (16, 16),
        hidden: tuple[int, ...] = (128, 128),
        out_gain: float = 1.0,
    ) -> None:
        super().__init__()
        if crop < 5 or crop % 2 == 0:
            raise ValueError(f"crop {crop} must be odd and at least 5")
        self.radius = rad = crop // 2
        self.plan_chunk = PLAN_CHUNK
        # Constants of the crop (not weights: kept out of the state dict): each planned plane's
        # padding value is ``fill + far * H * W`` (obstacle 1, distances unreachable, else 0);
        # ``offsets`` are the window's rows (and columns) relative to the agent's;
        # ``grid_planes`` the observation's channels the crop copies (obstacle, teammates,
        # explored, visitation); ``read_planes`` the crop planes each move reads as it is
        # (teammate distance, visitation, explored, unexplored, mine); ``cand`` the
        # flat crop cells of WAIT, UP, DOWN, LEFT, RIGHT.
        fill = torch.zeros(1, CROP_CHANNELS + 2, 1)
        fill[0, 0] = 1.0
        far = torch.zeros(1, CROP_CHANNELS + 2, 1)
        far[0, 7:] = 1.0
        self.register_buffer("fill", fill, persistent=False)
        self.register_buffer("far", far, persistent=False)
        self.register_buffer("offsets", torch.arange(crop) - rad, persistent=False)
        self.register_buffer("grid_planes", torch.tensor([0, 2, 3, 5]), persistent=False)
        self.register_buffer("read_planes", torch.tensor([6, 3, 2, 4, 5]), persistent=False)
        centre = rad * crop + rad
        moves = [centre, centre - crop, centre + crop, centre - 1, centre + 1]
        self.register_buffer("cand", torch.tensor(moves), persistent=False)
        c1, c2 = conv_channels
        self.conv = nn.Sequential(
            _init(nn.Conv2d(CROP_CHANNELS, c1, 3)),
            nn.ReLU(),
            _init(nn.Conv2d(c1, c2, 3, stride=2)),
            nn.ReLU(),
            nn.Flatten(),
        )
        side = (crop - 2 - 3) // 2 + 1
        size = c2 * side * side + 5 * ACTION_FEATURES + POOLED_FEATURES
        layers: list[nn.Module] = []
        for width in hidden:
            layers += [_init(nn.Linear(size, width)), nn.ReLU()]
            size = width
        self.trunk = nn.Sequential(*layers)
        self.out = _init(nn.Linear(size, out), gain=out_gain)
        self.feature_size = size

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.out(self.features(x))
        return out

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The last hidden layer's output (what a value head on a shared trunk reads)."""
        crop, numbers = self.inputs(x)
        y: torch.Tensor = self.trunk(torch.cat([self.conv(crop), numbers], dim=1))
        return y

    def out_layer(self) -> nn.Module:
        return self.out

    @property
    @torch.jit.unused
    def plan_size(self) -> int:
        """The width of :meth:`plan_flat`'s rows."""
        k = 2 * self.radius + 1
        return CROP_CHANNELS * k * k + 5 * ACTION_FEATURES + POOLED_FEATURES

    def plan_flat(self, x: torch.Tensor) -> torch.Tensor:
        """:meth:`inputs` as one row per sample, ``[B, 7 * K * K + 5 * 8 + 7]``: what
        :meth:`features_planned` reads. The planning has no weights, so a rollout step plans
        once for actor and critic, and an update plans its batch once for every epoch.

        Training only (never scripted): the distance fields come from the compiled BFS of
        :mod:`uavfleet.train.fields`, the same numbers as the exported module's wavefront."""
        from uavfleet.train.fields import bfs_fields

        with torch.no_grad():
            x = x.float()
            free, me, team, unexplored = _masks(x)
            first = bfs_fields(torch.cat([me, team, unexplored], dim=1), free)
            mine = unexplored & (first[:, 0:1] < first[:, 1:2])
            crop, numbers = self._read(x, free, unexplored, first, mine, bfs_fields(mine, free))
        return torch.cat([crop.flatten(1), numbers], dim=1)

    def features_planned(self, planned: torch.Tensor) -> torch.Tensor:
        """:meth:`features` from :meth:`plan_flat`'s rows."""
        k = 2 * self.radius + 1
        cells = CROP_CHANNELS * k * k
        crop = planned[:, :cells].reshape(-1, CROP_CHANNELS, k, k)
        y: torch.Tensor = self.trunk(torch.cat([self.conv(crop), planned[:, cells:]], dim=1))
        return y

    def forward_planned(self, planned: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` from :meth:`plan_flat`'s rows."""
        out: torch.Tensor = self.out(self.features_planned(planned))
        return out

    def inputs(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The crop ``[B, 7, K, K]`` and the numbers ``[B, 5 * 9 + 7]`` the learned part reads;
        planned without gradients."""
        with torch.no_grad():
            if x.shape[0] <= self.plan_chunk:
                return self._plan(x.float())
            parts = [self._plan(part.float()) for part in x.split(self.plan_chunk)]
            return torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts])

    def _plan(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        free, me, team, unexplored = _masks(x)
        # Distances from this agent, from its nearest teammate, to the nearest unexplored cell;
        # then to the nearest unexplored cell of its own Voronoi share ("mine").
        first = wavefront(torch.cat([me, team, unexplored], dim=1), free)
        mine = unexplored & (first[:, 0:1] < first[:, 1:2])
        return self._read(x, free, unexplored, first, mine, wavefront(mine, free))

    def _read(
        self,
        x: torch.Tensor,
        free: torch.Tensor,
        unexplored: torch.Tensor,
        first: torch.Tensor,
        mine: torch.Tensor,
        to_mine: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The crop and numbers from the masks and distance fields (``first``: from this agent,
        from its teammates, to the unexplored cells). Written as few, whole-batch tensor calls:
        at one row (a decision in flight) each call's fixed cost is most of its time."""
        b, h, w = x.shape[0], x.shape[2], x.shape[3]
        hw = float(h * w)
        # The planes of the egocentric crop; the first 7 (CROP_CHANNELS) go to the convs, the
        # last two are distances only read at the moves' cells.
        maps = torch.cat(
            [
                x.index_select(1, self.grid_planes),
                unexplored.float(),
                mine.float(),
                torch.clamp(first[:, 1:2], max=8.0) / 8.0,
                first[:, 2:3],
                to_mine,
            ],
            dim=1,
        )
        # The window's cells, read straight from the unpadded planes (padding a batch of
        # planes was a third of a training rollout's planning): a cell off the area reads the
        # plane's fill value (obstacle, unreachable distances, else 0) instead.
        k = 2 * self.radius + 1
        planes = maps.shape[1]
        flat = x[:, 1].flatten(1).argmax(1)
        rows = (flat // w)[:, None] + self.offsets
        cols = (flat % w)[:, None] + self.offsets
        rows_in, cols_in = rows.clamp(0, h - 1), cols.clamp(0, w - 1)
        inside = (rows_in == rows)[:, :, None] & (cols_in == cols)[:, None, :]
        index = ((rows_in * w)[:, :, None] + cols_in[:, None, :]).view(b, 1, k * k)
        crop = torch.where(
            inside.view(b, 1, k * k),
            maps.flatten(2).gather(2, index.expand(-1, planes, -1)),
            self.fill + self.far * hw,
        )
        # The candidate cells of WAIT, UP, DOWN, LEFT, RIGHT, read from the crop: [B, 9, 5].
        cand = crop.index_select(2, self.cand)
        blocked = cand[:, 0:1] > 0.5
        # How much closer each move brings the nearest unexplored cell and the nearest of mine,
        # in [-1, 1]; 0 where there is none or the move is blocked.
        dist = cand[:, 7:9]
        here = dist[:, :, 0:1]
        ok = (dist < hw) & (here < hw) & ~blocked
        gains = torch.where(ok, torch.clamp(here - dist, -1.0, 1.0), 0.0)
        per_action = torch.cat([gains, blocked.float(), cand.index_select(1, self.read_planes)], 1)

        counts = torch.cat([free, unexplored, mine], dim=1).flatten(2).sum(2).float()
        cells, n_unexp, n_mine = counts[:, 0].clamp(min=1.0), counts[:, 1], counts[:, 2]
        scale = float(h + w)
        pooled = torch.cat(
            [
                torch.stack(
                    [n_unexp / cells, n_mine / n_unexp.clamp(min=1.0), (n_mine == 0).float()], 1
                ),
                torch.clamp(here[:, :, 0], max=scale) / scale,
                torch.clamp(maps[:, 1].flatten(1).sum(1, keepdim=True), max=8.0) / 8.0,
                x[:, 6].flatten(1).amax(1, keepdim=True),
            ],
            dim=1,
        )
        numbers = torch.cat([per_action.transpose(1, 2).flatten(1), pooled], dim=1)
        return crop.view(b, planes, k, k)[:, : planes - 2], numbers


def _masks(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Free cells, this agent, teammates, unexplored free cells: ``bool [B, 1, H, W]`` each."""
    free = x[:, 0:1] < 0.5
    return free, x[:, 1:2] > 0.5, x[:, 2:3] > 0.5, free & (x[:, 3:4] < 0.5)
