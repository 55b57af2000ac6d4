"""The paper's networks: a small CNN trunk with a fully connected head, for actor and critic.

Actor: conv3x3(C->16) ReLU, conv3x3(16->16) ReLU, maxpool 2x2, FC 256 ReLU, FC 256 ReLU, 5 logits.
The critic has the same shape with ``out`` values (1, or one per agent for a central critic).
``arch="field"`` builds the size-agnostic :class:`uavfleet.train.fieldnet.FieldNet` instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from uavfleet.core.grid import NUM_ACTIONS
from uavfleet.core.observation import NUM_CHANNELS
from uavfleet.train.config import ARCHS
from uavfleet.train.fieldnet import FieldNet

#: Logit given to illegal actions: far below any real logit, finite so softmax stays defined.
MASKED_LOGIT = -1e9


def _layer_init(layer: nn.Linear | nn.Conv2d, gain: float = float(np.sqrt(2))) -> nn.Module:
    # Orthogonal init as in CleanRL's PPO: steadier early updates than the default.
    nn.init.orthogonal_(layer.weight, gain)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)
    return layer


class ConvNet(nn.Module):
    """The shared shape of actor and critic: ``[B, C, H, W] -> [B, out]``."""

    def __init__(
        self,
        in_channels: int,
        grid_shape: tuple[int, int],
        out: int,
        *,
        conv_channels: tuple[int, int] = (16, 16),
        conv_padding: int = 0,
        hidden: tuple[int, ...] = (256, 256),
        pool_each: bool = True,
        out_gain: float = 1.0,
    ) -> None:
        super().__init__()
        c1, c2 = conv_channels
        h, w = grid_shape
        # pool_each: a 2x2 max pool after each conv (about 108 k parameters at 20x20 instead of
        # 333 k with the single pool of the paper's layout).
        # A pool runs before its ReLU: max pooling and ReLU commute (ReLU is monotonic), so the
        # outputs and gradients are bit for bit those of conv-ReLU-pool, with a quarter of the
        # ReLU work (the update's third-largest cost). The conv layers keep their indices
        # (conv.0, conv.3 or conv.2), which are the checkpoints' parameter names.
        first: list[nn.Module] = [nn.MaxPool2d(2), nn.ReLU()] if pool_each else [nn.ReLU()]
        self.conv = nn.Sequential(
            _layer_init(nn.Conv2d(in_channels, c1, 3, padding=conv_padding)),
            *first,
            _layer_init(nn.Conv2d(c1, c2, 3, padding=conv_padding)),
            nn.MaxPool2d(2),
            nn.ReLU(),
            nn.Flatten(),
        )
        try:
            with torch.no_grad():
                features = int(self.conv(torch.zeros(1, in_channels, h, w)).shape[1])
        except RuntimeError:
            features = 0
        if features == 0:
            raise ValueError(
                f"grid {h}x{w} is too small for this network "
                "(use conv_padding=1 or pool_each=False)"
            )
        layers: list[nn.Module] = []
        size = features
        for width in hidden:
            layers += [_layer_init(nn.Linear(size, width)), nn.ReLU()]
            size = width
        layers.append(_layer_init(nn.Linear(size, out), gain=out_gain))
        self.head = nn.Sequential(*layers)

        self.feature_size = size

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.head(self.conv(x))
        return out

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The last hidden layer's output (what a value head on a shared trunk reads)."""
        y: torch.Tensor = self.conv(x)
        for layer in list(self.head)[:-1]:
            y = layer(y)
        return y

    def out_layer(self) -> nn.Module:
        return self.head[-1]


def make_actor(
    in_channels: int, grid_shape: tuple[int, int], arch: str = "conv", **sizes: Any
) -> ConvNet | FieldNet:
    # Small final gain: near-uniform initial policy (CleanRL uses 0.01).
    return _make(arch, in_channels, grid_shape, NUM_ACTIONS, 0.01, sizes)


def make_critic(
    in_channels: int, grid_shape: tuple[int, int], out: int = 1, arch: str = "conv", **sizes: Any
) -> ConvNet | FieldNet:
    return _make(arch, in_channels, grid_shape, out, 1.0, sizes)


def _make(
    arch: str,
    in_channels: int,
    grid_shape: tuple[int, int],
    out: int,
    gain: float,
    sizes: dict[str, Any],
) -> ConvNet | FieldNet:
    if arch == "field":
        # Reads the seven observation channels by name at any grid size; the conv layout
        # keys of the paper's CNN (padding, pooling) do not apply to it.
        if in_channels != NUM_CHANNELS:
            raise ValueError(f"the field network reads the {NUM_CHANNELS} observation channels")
        keep = {k: v for k, v in sizes.items() if k in ("conv_channels", "hidden")}
        return FieldNet(out, out_gain=gain, **keep)
    if arch != "conv":
        raise ValueError(f"arch {arch!r} must be one of {', '.join(ARCHS)}")
    return ConvNet(in_channels, grid_shape, out, out_gain=gain, **sizes)


def make_value_head(size: int, out: int = 1) -> nn.Linear:
    layer = _layer_init(nn.Linear(size, out), gain=1.0)
    assert isinstance(layer, nn.Linear)
    return layer


def masked_logits(logits: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """Illegal actions (``masks`` 0 or False; bool or the envs' int8) get :data:`MASKED_LOGIT`."""
    return logits.masked_fill(masks.logical_not(), MASKED_LOGIT)


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
