"""SIREN (Sitzmann et al. 2020) as a scene baseline, scored by the same meshing and evaluation.

SIREN fits one sine-activated MLP to a whole point cloud with its own losses: |f| on the
surface, exp(-100 |f|) at points drawn uniformly in the cube, 1 - cos to the normals and the
eikonal term, weighted 3e3 / 1e2 / 1e2 / 5e1 (``loss_functions.sdf`` of vsitzmann/siren); no
labels, no semantic or near-surface sampling, no continual schedule. This is panomap's own
scene model and trainer with that setting, not a second implementation:

- the network is ``scene.model`` with ``activation: sine`` and ``encoding: none``, 4 sine layers
  of 256 (SIREN's ``num_hidden_layers=3`` counts the layers after the first);
- it sees the same keyframes and the same replay memory as the base config; as SIREN is not a
  continual method, it takes the minimum of 1 step per keyframe while the points accumulate and
  then spends the rest of the base config's iteration budget on all of them at once;
- the weights are SIREN's in its normalised units converted to panomap's metres: SIREN takes
  every mean over the whole batch (on- and off-surface samples, half each), so a term that is
  zero on the other half counts 0.5x, and f in cube units is F / ``half_extent_m``.

The mesh is coloured by the nearest labelled map point (the paper's rule; SIREN has no labels),
and its map memory is the SDF network alone.
"""

from __future__ import annotations

from panomap.config import Config, load_config, with_overrides

# vsitzmann/siren loss_functions.sdf, in its normalised units.
SIREN_SURFACE_WEIGHT = 3e3
SIREN_OFF_WEIGHT = 1e2
SIREN_ALPHA_PER_UNIT = 1e2
SIREN_NORMAL_WEIGHT = 1e2
SIREN_EIKONAL_WEIGHT = 5e1
SIREN_LEARNING_RATE = 1e-4
# The grid and mask of configs/cpu_fourier.yaml, the preset that owns them for a global MLP.
GLOBAL_MLP_MESH = load_config("cpu_fourier").mesh.model_dump(
    include={"resolution_m", "mask_distance_m"})


def siren_config(base: Config, half_extent_m: float, num_keyframes: int) -> Config:
    """``base`` with SIREN's network, sampling and losses; the same points and budget."""
    t = base.train
    budget = t.iterations_per_keyframe * num_keyframes + t.final_iterations
    return with_overrides(
        base, "the SIREN baseline",
        model={"encoding": "none", "activation": "sine", "hidden_dim": 256,
               "num_hidden_layers": 4, "semantic_hidden_dim": 1,
               "semantic_num_hidden_layers": 1, "save_dtype": "float32"},
        sampling={"instance_points_per_iter": 0, "off_surface_points_per_iter": None,
                  "off_surface_global": 1.0, "off_surface_local": 0.0,
                  "off_surface_near": 0.0, "ray_near_samples": 0, "ray_free_samples": 0,
                  "ray_behind_samples": 0},
        loss={"surface_weight": 0.5 * SIREN_SURFACE_WEIGHT / half_extent_m,
              "off_surface_weight": 0.5 * SIREN_OFF_WEIGHT,
              "off_surface_alpha_per_m": SIREN_ALPHA_PER_UNIT / half_extent_m,
              "normal_weight": 0.5 * SIREN_NORMAL_WEIGHT,
              "eikonal_weight": SIREN_EIKONAL_WEIGHT, "eikonal_points_per_iter": None,
              "semantic_weight": 0.0, "ray_weight": 0.0, "gradient": "analytic"},
        train={"iterations_per_keyframe": 1,
               "final_iterations": max(budget - num_keyframes, 0),
               "learning_rate": SIREN_LEARNING_RATE, "export_points_voxel_m": None},
        # A global MLP's surface is decimetres off: the previous default's grid and mask.
        mesh={"color_by": "nearest", **GLOBAL_MLP_MESH},
    )


def sdf_network_bytes(model) -> int:
    """float32 bytes of what SIREN's map is: the SDF MLP (and its encoding's buffers)."""
    parts = list(model.sdf_net.state_dict().values()) + list(model.encoding.state_dict().values())
    return int(sum(t.numel() * 4 for t in parts))
