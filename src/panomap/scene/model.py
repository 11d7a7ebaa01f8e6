"""The scene model: encoding -> SDF MLP, and a parallel semantic MLP of the same kind.

The SDF MLP works in the normalised cube; ``half_extent_m`` (a buffer, saved with the weights)
turns its output into metres, so losses and the query API speak metres.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from panomap.config import ModelConfig
from panomap.scene.encoding import make_encoding


class Sine(nn.Module):
    def __init__(self, w0: float = 30.0):
        super().__init__()
        self.w0 = w0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sin(self.w0 * x)


def mlp(in_dim: int, hidden: int, layers: int, out_dim: int, activation: str) -> nn.Sequential:
    """``layers`` hidden layers of width ``hidden``; SIREN initialisation for ``sine``."""
    mods: list[nn.Module] = []
    dims = [in_dim] + [hidden] * layers
    for i in range(layers):
        lin = nn.Linear(dims[i], dims[i + 1])
        if activation == "sine":
            bound = 1.0 / dims[i] if i == 0 else math.sqrt(6.0 / dims[i]) / 30.0
            nn.init.uniform_(lin.weight, -bound, bound)
            mods += [lin, Sine()]
        else:
            mods += [lin, nn.ReLU()]
    out = nn.Linear(hidden, out_dim)
    if activation == "sine":  # SIREN initialises its linear output layer like the hidden ones
        bound = math.sqrt(6.0 / hidden) / 30.0
        nn.init.uniform_(out.weight, -bound, bound)
    mods.append(out)
    return nn.Sequential(*mods)


class SceneModel(nn.Module):
    def __init__(self, cfg: ModelConfig, half_extent_m: float, seed: int = 0):
        super().__init__()
        self.encoding = make_encoding(cfg, seed=seed)
        d = self.encoding.out_dim
        self.sdf_net = mlp(d, cfg.hidden_dim, cfg.num_hidden_layers, 1, cfg.activation)
        self.semantic_net = mlp(
            d, cfg.semantic_hidden_dim, cfg.semantic_num_hidden_layers, cfg.num_classes,
            cfg.activation,
        )
        self.register_buffer("half_extent_m", torch.tensor(float(half_extent_m)))

    def sdf_m(self, p_unit: torch.Tensor) -> torch.Tensor:
        """Signed distance in metres (positive outside, i.e. on the sensor's side)."""
        return self.sdf_net(self.encoding(p_unit)).squeeze(-1) * self.half_extent_m

    def semantic_logits(self, p_unit: torch.Tensor) -> torch.Tensor:
        return self.semantic_net(self.encoding(p_unit))


def model_bytes(model: nn.Module) -> int:
    """Bytes of the fp32 state_dict (parameters and buffers)."""
    return int(sum(t.numel() * 4 for t in model.state_dict().values()))
