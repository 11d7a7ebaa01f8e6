# The previous default (until 2026-12-16): the paper's Fourier MLP made fast on a 2-core CPU.
# Like every config file it lists what differs from the defaults (configs/cpu.yaml), here every
# field it sets. See docs/benchmarks-log/speed.md for what each change costs and buys. Same losses and
# samplers as paper.yaml; smaller batches and network, the semantic head
# only on the surface points, the eikonal term on a subset of off-surface points, and a final
# consolidation pass over the replay memory instead of many iterations per keyframe.
data:
  min_range_m: 1.5
  max_range_m: 80.0
  remove_dynamic: true
model:
  save_dtype: float32
  encoding: fourier
  fourier_sigma: 8.0
  num_frequencies: 64
  hidden_dim: 128
  num_hidden_layers: 3
  semantic_hidden_dim: 128
  semantic_num_hidden_layers: 3
  activation: relu
sampling:
  ray_near_samples: 0           # no ray samples (the default free-space supervision)
  ray_free_samples: 0
  ray_behind_samples: 0
  ray_normal_correction: false
  keyframe_every: 3
  surface_points_per_iter: 4096
  instance_points_per_iter: 512
  off_surface_points_per_iter: 4096
  replay_old_fraction: 0.75
  off_surface_global: 0.55
  off_surface_local: 0.35
  off_surface_near: 0.10
  near_surface_sigma_m: 0.1
  keyframe_voxel_size_m: 0.1    # one return per 10 cm voxel per keyframe (paper: all returns)
  replay_voxel_size_m: 0.2
  replay_points_per_voxel: 2
  replay_max_points: 1000000
loss:
  gradient: analytic            # autograd (double backward), as the paper
  ray_weight: 0.0
  ray_sigmoid_scale_m: 0.08
  eikonal_points_per_iter: 1024
  surface_weight: 3.0
  eikonal_weight: 1.0
  normal_weight: 1.0
  off_surface_weight: 0.1
  off_surface_alpha_per_m: 50.0
  semantic_weight: 0.1
train:
  iterations_per_keyframe: 8
  final_iterations: 240
  learning_rate: 1.0e-3
  checkpoint_every_keyframes: 10
  device: auto
  num_threads: 1
  export_points_voxel_m: null
mesh:
  resolution_m: 0.2
  mask_distance_m: 0.5
