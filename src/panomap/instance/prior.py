"""The category prior: a DeepSDF-style auto-decoder f(z, p) -> SDF, its loss and its file format.

The decoder is an MLP over the concatenation [z, p] of a latent shape code and a point of the unit
cube, with the input concatenated again half-way (DeepSDF's skip connection, which keeps the code
and the coordinates available to the deeper layers) and a tanh output in the cube's units.
Saved priors hold the decoder, its architecture and the training latents (fitting starts from
the one that explains a car's points best); the optimiser state for resuming lives in a separate
file so the shipped prior stays small.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import torch
from torch import nn

from panomap.config import Config, PriorConfig
from panomap.config.mapping import MAX_LAYERS, MAX_WIDTH
from panomap.errors import ConfigError, DataError
from panomap.io import tensorfile

PRIOR_KIND = "panomap-car-prior-2"


# The architecture's defaults are the config's prior section (``Config().prior``), the one
# source of them; a saved prior carries its own.
_DEFAULTS = Config().prior


@dataclass(frozen=True)
class PriorArch:
    latent_dim: int = _DEFAULTS.latent_dim
    hidden_dim: int = _DEFAULTS.hidden_dim
    num_layers: int = _DEFAULTS.num_layers  # the skip re-enters before layer num_layers // 2
    clamp_delta: float = _DEFAULTS.clamp_delta  # of the clamped L1 loss, in unit-cube units
    latent_sigma: float = _DEFAULTS.latent_sigma  # prior std of z: penalty ||z||^2 / sigma^2

    @classmethod
    def from_config(cls, cfg: PriorConfig) -> PriorArch:
        return cls(**{f.name: getattr(cfg, f.name) for f in fields(cls)})

    def __post_init__(self) -> None:
        # The layer before the skip outputs hidden_dim - (latent_dim + 3) features, so that the
        # re-entering input brings it back to hidden_dim: that count cannot be negative.
        # A saved prior carries its own arch: the config's bounds hold for it too, so a crafted
        # file cannot make even the meta-device shape check build 10^7 layers.
        if not (self.latent_dim <= MAX_WIDTH and self.hidden_dim <= MAX_WIDTH
                and self.num_layers <= MAX_LAYERS):
            raise ConfigError(f"prior architecture: latent_dim and hidden_dim must be at most "
                              f"{MAX_WIDTH} and num_layers at most {MAX_LAYERS}, not "
                              f"{self.latent_dim}, {self.hidden_dim} and {self.num_layers}.")
        if self.num_layers < 2 or self.hidden_dim < self.latent_dim + 3:
            raise ConfigError(
                f"prior architecture: needs at least 2 layers and hidden_dim >= latent_dim + 3 "
                f"for the skip connection, not {self.num_layers} layers, hidden_dim "
                f"{self.hidden_dim} and latent_dim {self.latent_dim}."
            )


class SdfDecoder(nn.Module):
    """f_epsilon(z, p): (B, latent_dim) codes and (B, 3) points -> (B,) signed distances."""

    def __init__(self, arch: PriorArch) -> None:
        super().__init__()
        self.arch = arch
        d_in = arch.latent_dim + 3
        self.skip_at = arch.num_layers // 2
        layers = []
        for i in range(arch.num_layers):
            fan_in = d_in if i == 0 else arch.hidden_dim
            fan_out = arch.hidden_dim - d_in if i + 1 == self.skip_at else arch.hidden_dim
            layers.append(nn.Linear(fan_in, fan_out))
        self.layers = nn.ModuleList(layers)
        self.out = nn.Linear(arch.hidden_dim, 1)

    def forward(self, z: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        x_in = torch.cat([z, p], dim=-1)
        x = x_in
        for i, layer in enumerate(self.layers):
            if i == self.skip_at:
                x = torch.cat([x, x_in], dim=-1)
            x = torch.relu(layer(x))
        return torch.tanh(self.out(x)).squeeze(-1)


def clamped_l1(pred: torch.Tensor, target: torch.Tensor, delta: float) -> torch.Tensor:
    """Eq. (14): |clamp(f, delta) - clamp(s, delta)| per sample."""
    return (pred.clamp(-delta, delta) - target.clamp(-delta, delta)).abs()


def latent_penalty(z: torch.Tensor, sigma: float) -> torch.Tensor:
    """||z||^2 / sigma^2 per code (the zero-mean Gaussian prior over shape codes)."""
    return (z * z).sum(dim=-1) / sigma**2


@dataclass
class CarPrior:
    """A trained prior: the decoder plus the latent codes of its training shapes."""

    decoder: SdfDecoder
    latents: torch.Tensor  # (num_shapes, latent_dim)
    names: list[str]
    info: dict

    @property
    def arch(self) -> PriorArch:
        return self.decoder.arch

    def save(self, path: Path) -> None:
        """Write atomically (temp file, fsync, os.replace): a crash keeps the previous file.

        The file is safetensors with a JSON header (:mod:`panomap.io.tensorfile`), so loading a
        prior from someone else never runs code from it."""
        state = {k: v.detach().to(torch.float32).cpu() for k, v in
                 self.decoder.state_dict().items()}
        blob = {"arch": asdict(self.arch), "decoder": state,
                "latents": self.latents.detach().cpu().float(), "names": list(self.names),
                "info": self.info}
        tensorfile.save(Path(path), blob, PRIOR_KIND)

    @classmethod
    def load(cls, path: Path, device: torch.device | str = "cpu") -> CarPrior:
        """Read a prior, checking every part's shape and dtype against its architecture first."""
        path = Path(path)
        if not path.is_file():
            legacy = path.with_suffix(".pt")
            if path.suffix != ".pt" and legacy.is_file():
                path = legacy  # names the old file in the error below
            else:
                raise DataError(f"{path}: prior file does not exist (train one with "
                                "'panomap prior train').")
        blob = tensorfile.load(path, PRIOR_KIND,
                               f"convert it once with 'panomap convert-legacy {path}'")
        return cls.from_blob(blob, path, device)

    @classmethod
    def from_blob(cls, blob: dict, path: Path, device: torch.device | str = "cpu") -> CarPrior:
        damaged = DataError(f"{path}: is a damaged panomap car prior file (missing parts, or "
                            "parts whose shape or dtype do not fit its architecture).")
        try:
            arch = PriorArch(**blob["arch"])
            with torch.device("meta"):  # shapes only: a hostile arch cannot allocate memory
                want = SdfDecoder(arch).state_dict()
            got, latents = blob["decoder"], blob["latents"]
            names, info = list(blob["names"]), dict(blob["info"])
            ok = (isinstance(got, dict) and set(got) == set(want)
                  and all(isinstance(got[k], torch.Tensor) and got[k].dtype == torch.float32
                          and got[k].shape == v.shape for k, v in want.items())
                  and isinstance(latents, torch.Tensor) and latents.dtype == torch.float32
                  and latents.shape == (len(names), arch.latent_dim)
                  and all(isinstance(n, str) for n in names)
                  and bool(torch.isfinite(latents).all())
                  and all(bool(torch.isfinite(t).all()) for t in got.values()))
        except (KeyError, TypeError, ValueError, RuntimeError, ConfigError):
            raise damaged from None
        if not ok:
            raise damaged
        decoder = SdfDecoder(arch)
        decoder.load_state_dict(got)
        decoder.to(device).eval()
        return cls(decoder, latents.to(device), names, info)
