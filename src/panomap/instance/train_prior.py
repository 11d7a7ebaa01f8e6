"""Training the category prior as a DeepSDF auto-decoder: decoder weights and one latent per shape.

Each step draws a few shapes and a random subset of each shape's cached samples, and minimises
the mean clamped L1 loss plus the Gaussian latent penalty. Learning rates follow a cosine decay
over the planned epochs (or the time limit). Every minute and at the end the prior is written
atomically, and so is a resume file with the optimiser state, so ``--resume`` continues where a
run stopped.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch

from panomap.config import PriorConfig
from panomap.errors import ConfigError, DataError
from panomap.instance.prior import CarPrior, PriorArch, SdfDecoder, clamped_l1, latent_penalty
from panomap.io import tensorfile

RESUME_KIND = "panomap-prior-resume-2"


def _time_limit_s(cfg: PriorConfig) -> float | None:
    return None if cfg.time_limit_min is None else 60.0 * cfg.time_limit_min


def resume_path(out: Path) -> Path:
    """Where the optimiser state of a run writing ``out`` is kept (not part of the prior)."""
    return Path(out).with_name(Path(out).stem + ".resume.safetensors")


def _progress(epoch: int, elapsed_s: float, cfg: PriorConfig) -> float:
    """Fraction of the run done: by epochs, or by time when a time limit is set (whichever leads).

    The learning rate decays over this fraction, so a time-limited run still ends annealed.
    """
    t = epoch / max(cfg.epochs, 1)
    limit_s = _time_limit_s(cfg)
    if limit_s is not None:
        t = max(t, elapsed_s / limit_s)
    return min(t, 1.0)


def _lr_factor(t: float, cfg: PriorConfig) -> float:
    return cfg.final_lr_fraction + (1 - cfg.final_lr_fraction) * 0.5 * (1 + math.cos(math.pi * t))


def _epoch(decoder, latents, samples, opt, cfg: PriorConfig, gen) -> float:
    """One pass over all shapes in random order; returns the mean clamped L1 loss."""
    num_shapes, num_samples, _ = samples.shape
    order = torch.randperm(num_shapes, generator=gen)
    losses = []
    for start in range(0, num_shapes, cfg.shapes_per_batch):
        ids = order[start:start + cfg.shapes_per_batch]
        pick = torch.randint(num_samples, (len(ids), cfg.points_per_shape), generator=gen)
        batch = samples[ids[:, None], pick]  # (b, P, 4)
        z = latents[ids][:, None, :].expand(-1, cfg.points_per_shape, -1)
        pred = decoder(z.reshape(-1, z.shape[-1]), batch[..., :3].reshape(-1, 3))
        data = clamped_l1(pred, batch[..., 3].reshape(-1), cfg.clamp_delta).mean()
        loss = data + latent_penalty(latents[ids], cfg.latent_sigma).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(data.detach()))
    return float(np.mean(losses))


def _save(out, decoder, latents, names, opt, epoch, history, gen, cfg, elapsed_s) -> None:
    info = {"epochs_done": epoch, "loss_history": history, "training": cfg.model_dump(mode="json"),
            "train_time_s": elapsed_s}
    CarPrior(decoder, latents.detach().clone(), names, info).save(out)
    state = {"optimizer": opt.state_dict(), "latents": latents.detach().clone(), "epoch": epoch,
             "history": history, "rng": gen.get_state(), "decoder": decoder.state_dict(),
             "elapsed_s": elapsed_s}
    tensorfile.save(resume_path(out), state, RESUME_KIND)


def train_prior(samples: np.ndarray, names: list[str], out: Path, cfg: PriorConfig,
                resume: bool = False, progress: bool = True) -> CarPrior:
    """Train on (num_shapes, num_samples, 4) cached samples and write the prior to ``out``, as
    the config's prior section says (the fields about the training set are the caller's)."""
    from tqdm import tqdm

    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    data = torch.from_numpy(np.ascontiguousarray(samples, dtype=np.float32))
    decoder = SdfDecoder(PriorArch.from_config(cfg))
    latents = torch.nn.Parameter(torch.randn(len(names), cfg.latent_dim) * cfg.latent_init_std)
    rates = (cfg.decoder_learning_rate, cfg.latent_learning_rate)
    opt = torch.optim.Adam([{"params": decoder.parameters(), "lr": rates[0]},
                            {"params": [latents], "lr": rates[1]}])
    start, history, done_s = 0, [], 0.0
    if resume and resume_path(out).is_file():
        path = resume_path(out)
        state = tensorfile.load(path, RESUME_KIND, f"convert it once with 'panomap "
                                f"convert-legacy {path}', or train without --resume")
        try:
            decoder.load_state_dict(state["decoder"])
            with torch.no_grad():
                latents.copy_(state["latents"])
        except RuntimeError:  # tensor shapes differ: another architecture or shape count
            raise ConfigError(
                f"{path}: was written for another architecture or number of shapes; "
                "resume with the same settings or train without --resume."
            ) from None
        except (KeyError, TypeError):
            raise DataError(f"{path}: is a damaged prior resume file.") from None
        try:
            opt.load_state_dict(state["optimizer"])
            start, history = int(state["epoch"]), [float(v) for v in state["history"]]
            gen.set_state(state["rng"])
            done_s = float(state.get("elapsed_s", 0.0))
        except (KeyError, TypeError, ValueError, RuntimeError):
            raise DataError(f"{path}: is a damaged prior resume file.") from None
    began = last_save = time.monotonic()
    bar = tqdm(range(start, cfg.epochs), desc="prior", unit="epoch", disable=not progress,
               initial=start, total=cfg.epochs)
    for epoch in bar:
        t = _progress(epoch, done_s + time.monotonic() - began, cfg)
        for group, base in zip(opt.param_groups, rates, strict=True):
            group["lr"] = base * _lr_factor(t, cfg)
        history.append(_epoch(decoder, latents, data, opt, cfg, gen))
        bar.set_postfix(loss=f"{history[-1]:.5f}", lr=f"{_lr_factor(t, cfg):.2f}")
        now = time.monotonic()
        elapsed = done_s + now - began
        finished = epoch + 1 == cfg.epochs or _progress(epoch + 1, elapsed, cfg) >= 1.0
        if finished or now - last_save > cfg.checkpoint_every_s:
            _save(out, decoder, latents, names, opt, epoch + 1, history, gen, cfg, elapsed)
            last_save = now
        if finished:
            break
    return CarPrior.load(out)
