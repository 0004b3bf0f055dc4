"""The paper's SE-ResNet (Table 1) and its building blocks.

Order as in torchvision's resnet.py: helpers, building blocks (the SE attention layer of eqs. 2–4 and the
bottleneck residual block that takes any attention layer), the network, a private factory, the public builders.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import cast

import torch
from torch import nn

from hredm.errors import ConfigError

AttentionLayer = Callable[[int], nn.Module]
"""Builds a channel-attention module for a given number of channels (or ``None`` for a plain ResNet)."""


def conv_bn(in_channels: int, out_channels: int, kernel_size: int, stride: int = 1) -> nn.Sequential:
    """A bias-free convolution followed by batch normalisation."""
    conv = nn.Conv2d(in_channels, out_channels, kernel_size, stride, padding=kernel_size // 2, bias=False)
    return nn.Sequential(conv, nn.BatchNorm2d(out_channels))


class SqueezeExcite(nn.Module):
    """Squeeze-and-excitation (Hu et al.; the paper's eqs. 2–4).

    ``z = mean_{H,W}(u)`` (eq. 2), ``s = σ(W2 δ(W1 z))`` (eq. 3), ``x̃_c = s_c · u_c`` (eq. 4), with
    ``W1 ∈ R^{C/r × C}`` and ``W2 ∈ R^{C × C/r}``.

    Args:
        channels: ``C``, the channels of the feature map.
        reduction: ``r``, the reduction ratio (Table 1: 16, so ``fc, [8, 128]`` for 128 channels).
    """

    def __init__(self, channels: int, reduction: int = 16) -> None:
        super().__init__()
        hidden = max(1, channels // reduction)
        self.fc1 = nn.Linear(channels, hidden)
        self.fc2 = nn.Linear(hidden, channels)

    def forward(self, u: torch.Tensor) -> torch.Tensor:
        z = u.mean(dim=(2, 3))  # eq. (2): squeeze
        s = torch.sigmoid(self.fc2(torch.relu(self.fc1(z))))  # eq. (3): excite
        return u * s[:, :, None, None]  # eq. (4): rescale


class Bottleneck(nn.Module):
    """The SE-residual module of Fig. 2: 1×1 → 3×3 → 1×1 convolutions, an attention layer, then the shortcut.

    Args:
        in_channels: Channels entering the block.
        width: Channels of the 1×1 and 3×3 convolutions (Table 1: 32, 64, 128, 256).
        stride: Stride of the 3×3 convolution (2 where a stage halves the resolution).
        attention: Attention layer applied to the residual branch before the addition; ``None`` for none.
        expansion: Output channels are ``width * expansion`` (Table 1: 4).
    """

    def __init__(
        self, in_channels: int, width: int, stride: int = 1, attention: AttentionLayer | None = None, expansion: int = 4
    ) -> None:
        super().__init__()
        out_channels = width * expansion
        last = conv_bn(width, out_channels, 1)
        # Zero-initialised last BN: each block starts as the identity, which lets a deep net train from scratch.
        nn.init.zeros_(cast(nn.BatchNorm2d, last[1]).weight)
        self.residual = nn.Sequential(
            conv_bn(in_channels, width, 1),
            nn.ReLU(inplace=True),
            conv_bn(width, width, 3, stride),
            nn.ReLU(inplace=True),
            last,
        )
        self.attention = attention(out_channels) if attention is not None else nn.Identity()
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or in_channels != out_channels:
            self.shortcut = conv_bn(in_channels, out_channels, 1, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.attention(self.residual(x)) + self.shortcut(x))


class SEResNet(nn.Module):
    """A residual network of bottleneck stages with pluggable channel attention.

    The stem (Table 1 does not give it) is a 3×3/2 convolution to ``stem_channels // 2`` and a 3×3/1 convolution
    to ``stem_channels``: 64×64 → 32×32, the resolution of Table 1's first stage, without a max-pool, which would
    discard most of a 64-pixel face.

    Args:
        depths: Blocks per stage (Table 1: 3, 4, 6, 3).
        widths: Bottleneck width per stage (Table 1: 32, 64, 128, 256).
        num_classes: Outputs of the fully connected head.
        attention: Attention layer of every block (``SqueezeExcite`` for SE-ResNet, ``None`` for ResNet).
        in_channels: Input channels (Table 1: 3).
        stem_channels: Channels after the stem.
    """

    def __init__(
        self,
        depths: Sequence[int],
        widths: Sequence[int],
        num_classes: int = 5,
        attention: AttentionLayer | None = SqueezeExcite,
        in_channels: int = 3,
        stem_channels: int = 64,
    ) -> None:
        super().__init__()
        if len(depths) != len(widths) or not depths:
            raise ConfigError(f"depths and widths must be non-empty and of equal length, got {depths} and {widths}")
        self.stem = nn.Sequential(
            conv_bn(in_channels, stem_channels // 2, 3, stride=2),
            nn.ReLU(inplace=True),
            conv_bn(stem_channels // 2, stem_channels, 3),
            nn.ReLU(inplace=True),
        )
        stages, channels = [], stem_channels
        for index, (depth, width) in enumerate(zip(depths, widths, strict=True)):
            blocks = []
            for block in range(depth):
                stride = 2 if index > 0 and block == 0 else 1
                blocks.append(Bottleneck(channels, width, stride, attention))
                channels = width * 4
            stages.append(nn.Sequential(*blocks))
        self.stages = nn.Sequential(*stages)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.fc = nn.Linear(channels, num_classes)
        self.num_features = channels

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        """The last stage's feature map (Table 1: 4×4×1024 for a 64×64 input)."""
        return self.stages(self.stem(x))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(torch.flatten(self.pool(self.forward_features(x)), 1))


@dataclass(frozen=True)
class ModelSpec:
    """A registered architecture: how to build it and what it is."""

    name: str
    depths: tuple[int, ...]
    widths: tuple[int, ...]
    attention: AttentionLayer | None
    description: str


def _build(spec: ModelSpec, num_classes: int) -> SEResNet:
    return SEResNet(spec.depths, spec.widths, num_classes, spec.attention)


MODELS: dict[str, ModelSpec] = {
    "se_resnet50": ModelSpec(
        "se_resnet50",
        (3, 4, 6, 3),
        (32, 64, 128, 256),
        partial(SqueezeExcite, reduction=16),
        "Table 1: SE-ResNet-50 with widths 32/64/128/256 (outputs 128/256/512/1024), SE reduction 16",
    ),
    "resnet50": ModelSpec(
        "resnet50", (3, 4, 6, 3), (32, 64, 128, 256), None, "Table 1 without SE: the plain ResNet variant"
    ),
    "se_resnet_small": ModelSpec(
        "se_resnet_small",
        (2, 2, 2, 2),
        (16, 32, 64, 128),
        partial(SqueezeExcite, reduction=16),
        "A smaller SE-ResNet for slow machines: 2 blocks per stage, half the widths",
    ),
}


def build_model(name: str, num_classes: int = 5) -> SEResNet:
    """Build a registered architecture by name.

    Raises:
        ConfigError: If no architecture has that name.
    """
    try:
        spec = MODELS[name]
    except KeyError:
        raise ConfigError(f"unknown model {name!r}; expected one of {', '.join(MODELS)}") from None
    return _build(spec, num_classes)


def se_resnet50(num_classes: int = 5) -> SEResNet:
    """The paper's SE-ResNet (Table 1)."""
    return build_model("se_resnet50", num_classes)


def se_resnet_small(num_classes: int = 5) -> SEResNet:
    """A smaller SE-ResNet for slow machines."""
    return build_model("se_resnet_small", num_classes)
