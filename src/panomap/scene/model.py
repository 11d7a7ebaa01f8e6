"""The scene model: encoding -> SDF MLP, and a parallel semantic MLP of the same kind.

The SDF MLP works in the normalised cube; ``half_extent_m`` (a buffer, saved with the weights)
turns its output into metres, so losses and the query API speak metres. A global encoding
(Fourier, positional, none) gives an output in cube units, scaled by ``half_extent_m``; a local
feature grid (hash_grid, sparse_grid) learns metres directly, because its fine levels only ever
see centimetres and a x100 output scale would make their steps a hundred times too large.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from panomap.config import ModelConfig
from panomap.scene.encoding import LOCAL_ENCODINGS, make_encoding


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
            # In place: a training step's ReLU then rewrites the layer's output instead of
            # streaming a second copy of each (rows, hidden) activation through memory.
            mods += [lin, nn.ReLU(inplace=True)]
    out = nn.Linear(hidden, out_dim)
    if activation == "sine":  # SIREN initialises its linear output layer like the hidden ones
        bound = math.sqrt(6.0 / hidden) / 30.0
        nn.init.uniform_(out.weight, -bound, bound)
    mods.append(out)
    return nn.Sequential(*mods)


# Points per chunk of an inference query: small enough that the (chunk, hidden) activations
# stay in the cache, large enough to amortise the calls (benchmarks/speed.py's query rows).
INFERENCE_CHUNK = 16_384


def _run_mlp(net: nn.Sequential, h: torch.Tensor) -> torch.Tensor:
    """``net(h)`` without autograd, ReLU in place (no second copy of each activation)."""
    for layer in net:
        h = layer(h) if not isinstance(layer, nn.ReLU) else h.relu_()
    return h


class SceneModel(nn.Module):
    def __init__(self, cfg: ModelConfig, half_extent_m: float, seed: int = 0):
        super().__init__()
        self.encoding = make_encoding(cfg, half_extent_m, seed=seed)
        d = self.encoding.out_dim
        self.sdf_net = mlp(d, cfg.hidden_dim, cfg.num_hidden_layers, 1, cfg.activation)
        self.semantic_net = mlp(
            d, cfg.semantic_hidden_dim, cfg.semantic_num_hidden_layers, cfg.num_classes,
            cfg.activation,
        )
        self.register_buffer("half_extent_m", torch.tensor(float(half_extent_m)))
        self.save_dtype = cfg.save_dtype
        self.output_scale_m = 1.0 if cfg.encoding in LOCAL_ENCODINGS else float(half_extent_m)

    def sdf_m(self, p_unit: torch.Tensor) -> torch.Tensor:
        """Signed distance in metres (positive outside, i.e. on the sensor's side)."""
        return self.sdf_net(self.encoding(p_unit)).squeeze(-1) * self.output_scale_m

    def semantic_logits(self, p_unit: torch.Tensor) -> torch.Tensor:
        return self.semantic_net(self.encoding(p_unit))

    def sdf_and_logits(self, p_unit: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both heads from one encoding pass (the grid lookup is the expensive part)."""
        h = self.encoding(p_unit)
        return self.sdf_net(h).squeeze(-1) * self.output_scale_m, self.semantic_net(h)

    @torch.inference_mode()
    def query(self, p_unit: torch.Tensor, sdf: bool = True, semantics: bool = False,
              chunk: int = INFERENCE_CHUNK) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """(SDF in metres, semantic logits) of points that need no gradient, in one encoding
        pass per chunk and either head or both, with no autograd graph and the activations
        applied in place: the path of the mesher, the query API, the viewer and eval."""
        f = torch.empty(len(p_unit), device=p_unit.device) if sdf else None
        z = (torch.empty(len(p_unit), self.semantic_net[-1].out_features, device=p_unit.device)
             if semantics else None)
        for s in range(0, len(p_unit), chunk):
            h = self.encoding(p_unit[s:s + chunk])
            if f is not None:
                f[s:s + chunk] = _run_mlp(self.sdf_net, h).squeeze(-1) * self.output_scale_m
            if z is not None:
                z[s:s + chunk] = _run_mlp(self.semantic_net, h)
        return f, z


    def export_state_dict(self, save_dtype: str = "float32") -> dict[str, torch.Tensor]:
        """The weights as saved in the query map: the grid features in ``save_dtype`` (half
        precision halves the map; features are small numbers near 1e-2, well inside fp16's
        range), everything else as trained. Loading casts back to float32."""
        out = {k: v.detach().cpu() for k, v in self.state_dict().items()}
        if save_dtype == "float16" and "encoding.table" in out:
            out["encoding.table"] = out["encoding.table"].to(torch.float16)
        return out


def model_bytes(model: nn.Module, save_dtype: str | None = None) -> int:
    """Bytes of the weights as saved (parameters and buffers; grid features in ``save_dtype``,
    by default the model config's)."""
    if isinstance(model, SceneModel):
        state = model.export_state_dict(save_dtype or model.save_dtype)
    else:
        state = model.state_dict()
    return int(sum(t.numel() * t.element_size() for t in state.values()))
