"""The CNN pools before its ReLU: the numbers of the paper's conv-ReLU-pool, forward and back."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from uavfleet.train.config import FAST, LEAN, build_config
from uavfleet.train.networks import count_parameters, make_actor


def _as_drawn(net: nn.Module, pool_each: bool) -> nn.Sequential:
    """The same layers in the paper's order: each ReLU right after its conv."""
    conv = net.conv  # type: ignore[union-attr]
    c1, c2 = conv[0], conv[3 if pool_each else 2]
    first = [nn.ReLU(), nn.MaxPool2d(2)] if pool_each else [nn.ReLU()]
    trunk = nn.Sequential(c1, *first, c2, nn.ReLU(), nn.MaxPool2d(2), nn.Flatten())
    return nn.Sequential(trunk, net.head)  # type: ignore[union-attr]


@pytest.mark.parametrize("pool_each", [True, False])
def test_pooling_before_the_relu_changes_no_output_and_no_gradient(pool_each):
    torch.manual_seed(3)
    net = make_actor(7, (12, 10), conv_padding=1, pool_each=pool_each, hidden=(32,))
    reference = _as_drawn(net, pool_each)
    # observation-like inputs: many exact zeros and ties, where an argmax could differ
    x = (torch.rand(64, 7, 12, 10) * 3).floor() / 3
    a, b = net(x), reference(x)
    assert torch.equal(a, b)
    grads = []
    for out in (a, b):
        net.zero_grad()
        out.square().sum().backward()
        grads.append([p.grad.clone() for p in net.parameters()])
    for g_net, g_ref in zip(*grads, strict=True):
        assert torch.equal(g_net, g_ref)


def test_the_lean_preset_changes_only_the_learner():
    changed = {k for k in LEAN if LEAN[k] != FAST.get(k)}
    assert changed == {"conv_channels", "hidden", "update_epochs"}
    lean, fast = build_config("lean"), build_config("fast")
    sizes = [
        count_parameters(
            make_actor(7, c.grid_shape, conv_channels=tuple(c.conv_channels),
                       conv_padding=c.conv_padding, hidden=tuple(c.hidden), pool_each=c.pool_each)
        )
        for c in (lean, fast)
    ]  # fmt: skip
    assert sizes == [70_165, 173_077]  # the figures in config.py and docs/training.md
