"""Input encodings of the scene model: the paper's Gaussian Fourier features and the ablations."""

from __future__ import annotations

import math

import torch
from torch import nn

from panomap.config import ModelConfig


class FourierEncoding(nn.Module):
    """gamma(p) = [a cos(2 pi B p), a sin(2 pi B p)], B ~ N(0, sigma^2) (Tancik et al. 2020).

    ``a`` is 1 for every frequency (the paper gives no other choice). With ``learnable=True``
    B is a parameter (learnable Fourier features, Li et al. 2021), else a fixed buffer.
    """

    def __init__(self, num_frequencies: int, sigma: float, learnable: bool = False, seed: int = 0):
        super().__init__()
        gen = torch.Generator().manual_seed(seed)
        b = torch.randn(num_frequencies, 3, generator=gen).mul_(sigma)  # in place: see hash_grid
        if learnable:
            self.B = nn.Parameter(b)
        else:
            self.register_buffer("B", b)
        self.out_dim = 2 * num_frequencies

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        proj = 2.0 * math.pi * p @ self.B.T
        return torch.cat([torch.cos(proj), torch.sin(proj)], dim=-1)


class PositionalEncoding(nn.Module):
    """NeRF-style axis-aligned sin/cos at 2^k pi, k < levels, concatenated with p."""

    def __init__(self, levels: int):
        super().__init__()
        self.register_buffer("freqs", (2.0 ** torch.arange(levels)) * math.pi)
        self.out_dim = 3 + 6 * levels

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        proj = (p[..., None] * self.freqs).flatten(-2)
        return torch.cat([p, torch.sin(proj), torch.cos(proj)], dim=-1)


class IdentityEncoding(nn.Module):
    """No encoding: the raw coordinates (the paper's 'no encoding' ablation)."""

    out_dim = 3

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        return p


LOCAL_ENCODINGS = ("hash_grid", "sparse_grid")


def make_encoding(cfg: ModelConfig, half_extent_m: float = 1.0, seed: int = 0) -> nn.Module:
    """The encoding ``cfg.encoding`` names; the grids need the cube's size in metres."""
    if cfg.encoding == "hash_grid":
        from panomap.scene.hash_grid import hash_grid_from_config

        return hash_grid_from_config(cfg, half_extent_m, seed=seed)
    if cfg.encoding == "sparse_grid":
        from panomap.scene.sparse_grid import sparse_grid_from_config

        return sparse_grid_from_config(cfg, half_extent_m, seed=seed)
    if cfg.encoding == "fourier":
        return FourierEncoding(cfg.num_frequencies, cfg.fourier_sigma, learnable=False, seed=seed)
    if cfg.encoding == "learnable_fourier":
        return FourierEncoding(cfg.num_frequencies, cfg.fourier_sigma, learnable=True, seed=seed)
    if cfg.encoding == "positional":
        return PositionalEncoding(cfg.positional_levels)
    return IdentityEncoding()
