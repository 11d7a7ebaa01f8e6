"""The whole config tree, ``Config``: each section's class defaults are the default preset."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from panomap.config import mapping as m
from panomap.config import stages as st
from panomap.config.odometry import OdometryConfig
from panomap.config.section import Section

CONFIG_DIR = Path(__file__).parent.parent / "configs"  # the presets, beside this package

DEFAULT_PRESET = "cpu"  # configs/cpu.yaml is empty: the preset *is* the class defaults


class Config(Section):
    """The whole tree. ``Config()`` is the default preset (``cpu``); a YAML file or a ``--set``
    lists only what differs from it. A section given in part keeps the defaults for the rest."""

    data: m.DataConfig = Field(default_factory=m.DataConfig)
    scene: m.SceneConfig = Field(default_factory=m.SceneConfig)
    model: m.ModelConfig = Field(default_factory=m.ModelConfig)
    sampling: m.SamplingConfig = Field(default_factory=m.SamplingConfig)
    loss: m.LossConfig = Field(default_factory=m.LossConfig)
    train: m.TrainConfig = Field(default_factory=m.TrainConfig)
    mesh: st.MeshConfig = Field(default_factory=st.MeshConfig)
    eval: st.EvalConfig = Field(default_factory=st.EvalConfig)
    instance: st.InstanceConfig = Field(default_factory=st.InstanceConfig)
    prior: st.PriorConfig = Field(default_factory=st.PriorConfig)
    sim: st.SimConfig = Field(default_factory=st.SimConfig)
    odometry: OdometryConfig = Field(default_factory=OdometryConfig)
    tiles: m.TilesConfig = Field(default_factory=m.TilesConfig)
