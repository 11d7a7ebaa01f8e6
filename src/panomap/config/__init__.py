"""panomap's configuration: pydantic models whose field names are the YAML keys.

Units are part of the names (``max_range_m``). ``Config()`` is the default preset; a YAML file
or a ``--set section.key=value`` lists only what differs from it. The sections live in
:mod:`panomap.config.mapping` (what ``panomap map`` trains with) and
:mod:`panomap.config.stages` (meshing, evaluation, instances, the prior, the simulator); reading
and writing them in :mod:`panomap.config.load`.
"""

from __future__ import annotations

from panomap.config.load import (
    config_from_dict,
    dump_config,
    load_config,
    resolve_config_path,
    with_assignments,
    with_overrides,
)
from panomap.config.mapping import (
    DataConfig,
    LossConfig,
    ModelConfig,
    SamplingConfig,
    SceneConfig,
    TilesConfig,
    TrainConfig,
)
from panomap.config.odometry import OdometryConfig
from panomap.config.section import Section
from panomap.config.stages import EvalConfig, InstanceConfig, MeshConfig, PriorConfig, SimConfig
from panomap.config.tree import CONFIG_DIR, DEFAULT_PRESET, Config

__all__ = [
    "CONFIG_DIR", "DEFAULT_PRESET", "Config", "DataConfig", "EvalConfig", "InstanceConfig",
    "LossConfig", "MeshConfig", "ModelConfig", "OdometryConfig", "PriorConfig", "SamplingConfig",
    "SceneConfig", "Section", "SimConfig", "TilesConfig", "TrainConfig", "config_from_dict",
    "dump_config", "load_config", "resolve_config_path", "with_assignments", "with_overrides",
]
