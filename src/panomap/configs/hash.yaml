data:
  min_range_m: 1.5
  max_range_m: 80.0
  remove_dynamic: true
model:
  encoding: hash_grid
  grid_levels: 10
  grid_coarsest_cell_m: 3.2
  grid_finest_cell_m: 0.1
  grid_log2_table_size: 17
  grid_features_per_level: 2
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
  keyframe_voxel_size_m: 0.1
  replay_voxel_size_m: 0.2
  replay_points_per_voxel: 2
  replay_max_points: 1000000
  ray_near_samples: 3
  ray_free_samples: 1
  ray_near_sigma_m: 0.15
loss:
  gradient: finite_difference
  eikonal_points_per_iter: 1024
  eikonal_weight: 0.1
  surface_weight: 0.0
  normal_weight: 0.0
  off_surface_weight: 0.0
  semantic_weight: 0.1
  ray_weight: 1.0
  ray_sigmoid_scale_m: 0.08
train:
  iterations_per_keyframe: 8
  final_iterations: 240
  learning_rate: 1.0e-2
  checkpoint_every_keyframes: 10
  device: auto
  num_threads: 1
mesh:
  resolution_m: 0.1
