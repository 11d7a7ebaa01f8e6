# The default preset: Config() is this file, and every other config file lists what differs from
# it. A multi-resolution hash grid (10 levels, 3.2 m to 0.1 m cells, 2^16 rows of 2 features each)
# under a 2x64 SDF MLP and a 2x64 semantic MLP, trained with SHINE/PIN-SLAM-style ray samples
# (a BCE against the projective distance near, in front of and behind each hit) and a
# finite-difference eikonal term; the paper's three-layer off-surface samples feed the eikonal
# term. See BENCHMARKS.md "Geometric fidelity" for what each part buys. configs/cpu_fourier.yaml is
# the previous default, configs/paper.yaml the paper's setting.
data:
  min_range_m: 1.5
  max_range_m: 80.0
  remove_dynamic: true
model:
  encoding: hash_grid
  grid_levels: 10
  grid_coarsest_cell_m: 3.2
  grid_finest_cell_m: 0.1
  grid_log2_table_size: 16
  grid_features_per_level: 2
  save_dtype: float16           # the query map keeps the grid features in half precision
  hidden_dim: 64
  num_hidden_layers: 2
  semantic_hidden_dim: 64
  semantic_num_hidden_layers: 2
  activation: relu
sampling:
  keyframe_every: 3
  surface_points_per_iter: 4096
  instance_points_per_iter: 512
  off_surface_points_per_iter: 1024
  replay_old_fraction: 0.75
  off_surface_global: 0.55
  off_surface_local: 0.35
  off_surface_near: 0.10
  near_surface_sigma_m: 0.1
  keyframe_voxel_size_m: 0.1    # one return per 10 cm voxel per keyframe (paper: all returns)
  replay_voxel_size_m: 0.2
  replay_points_per_voxel: 2
  replay_max_points: 1000000
  ray_near_samples: 3           # per surface point: offsets ~ N(0, 0.15 m) along its ray
  ray_free_samples: 1           # uniform between the sensor and the hit
  ray_behind_samples: 1         # 0.3-0.6 m behind the hit: no second sheet under the road
  ray_behind_m: 0.6
  ray_near_sigma_m: 0.15
  ray_normal_correction: true   # near targets: distance to the hit's tangent plane
loss:
  gradient: finite_difference   # no double backward through the grid
  eikonal_points_per_iter: 1024
  eikonal_weight: 0.1
  surface_weight: 0.0           # the ray BCE holds the surface
  normal_weight: 0.0
  off_surface_weight: 0.0
  off_surface_alpha_per_m: 50.0
  semantic_weight: 0.1
  ray_weight: 1.0
  ray_sigmoid_scale_m: 0.08
train:
  iterations_per_keyframe: 8
  final_iterations: 240
  learning_rate: 1.0e-2
  checkpoint_every_keyframes: 10
  device: auto
  num_threads: auto             # both cores when they are free, one when another job holds one
  export_points_voxel_m: 0.25   # the mesher's mask points, thinned to one per 25 cm
mesh:
  resolution_m: 0.1
  mask_distance_m: 0.2          # mesh only cells this close to a map point (floaters go)
