"""The whole config tree, ``Config``: its defaults are the default preset, ``configs/cpu.yaml``."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml
from pydantic import model_validator

from panomap.config import mapping as m
from panomap.config import stages as st
from panomap.config.section import Section

CONFIG_DIR = Path(__file__).parent.parent / "configs"  # the presets, beside this package

DEFAULT_PRESET = "cpu"


@lru_cache(maxsize=1)
def _default_preset() -> dict[str, Any]:
    return yaml.safe_load((CONFIG_DIR / f"{DEFAULT_PRESET}.yaml").read_text()) or {}


class Config(Section):
    """The whole tree. ``Config()`` is the default preset, ``configs/cpu.yaml``; a YAML file or a
    ``--set`` lists only what differs from it."""

    data: m.DataConfig
    scene: m.SceneConfig
    model: m.ModelConfig
    sampling: m.SamplingConfig
    loss: m.LossConfig
    train: m.TrainConfig
    mesh: st.MeshConfig
    eval: st.EvalConfig
    instance: st.InstanceConfig
    prior: st.PriorConfig
    sim: st.SimConfig
    odometry: m.OdometryConfig
    tiles: m.TilesConfig

    @model_validator(mode="before")
    @classmethod
    def _preset_sections(cls, values: Any) -> Any:
        """A section not given is the default preset's (the fields the preset leaves out keep
        the class defaults, which follow the paper)."""
        if not isinstance(values, dict):
            return values
        preset = _default_preset()
        return {**{name: preset.get(name, {}) for name in cls.model_fields}, **values}
