# The paper's setting (Method A-B, Training), for a GPU. Like every config file it lists what
# differs from the defaults (configs/cpu.yaml); `panomap config dump -c paper` shows all fields.
data:
  min_range_m: 1.5
  max_range_m: 80.0
  remove_dynamic: true          # outliers (raw 1) and moving classes (252-259) are deleted
model:
  save_dtype: float32
  encoding: fourier             # gamma(p) = [a cos(2 pi B p), a sin(2 pi B p)], B ~ N(0, sigma^2)
  fourier_sigma: 8.0            # cycles per unit of [-1,1]^3 (the paper sweeps it per dataset)
  num_frequencies: 128
  hidden_dim: 256               # SDF MLP: 4 hidden layers of 256
  num_hidden_layers: 4
  semantic_hidden_dim: 256      # parallel semantic MLP of the same structure
  semantic_num_hidden_layers: 4
  activation: relu
sampling:
  ray_near_samples: 0           # no ray samples (the default free-space supervision)
  ray_free_samples: 0
  ray_behind_samples: 0
  ray_normal_correction: false
  keyframe_every: 3             # every third scan is a keyframe
  surface_points_per_iter: 140000   # N_g
  instance_points_per_iter: 6000    # n_o
  off_surface_points_per_iter: null # "an equal number of off-surface points"
  replay_old_fraction: 0.75     # 75 % previous keyframes, 25 % the newest
  off_surface_global: 0.55      # lambda_g
  off_surface_local: 0.35       # lambda_l
  off_surface_near: 0.10        # lambda_n
  near_surface_sigma_m: 0.1     # sigma_h in METRES (the paper's 0.0003 of the unit cube is ~0.1 m on KITTI 00)
  keyframe_voxel_size_m: null   # every return of a keyframe
  replay_points_per_voxel: 4
  replay_max_points: 2000000
loss:                           # eq. (14) is an unweighted sum: every weight is 1
  gradient: analytic            # autograd (double backward), as the paper
  ray_weight: 0.0
  eikonal_points_per_iter: null # eikonal on every point
  surface_weight: 1.0
  eikonal_weight: 1.0
  normal_weight: 1.0
  off_surface_weight: 1.0
  off_surface_alpha_per_m: 50.0 # alpha >> 1 (per metre of |F|)
  semantic_weight: 1.0
train:
  iterations_per_keyframe: 30   # the paper's "epochs" (5 or 30)
  final_iterations: 0
  learning_rate: 1.0e-4
  checkpoint_every_keyframes: 10
  device: auto
  num_threads: null             # auto: the cores the load average leaves free
  export_points_voxel_m: null   # every replay point stays in the map
mesh:
  resolution_m: 0.2
  mask_distance_m: 0.5
  min_confidence: 0.0           # the paper meshes every cell near the map: no confidence cut
