# After the authors' released code (github liangyongshi/city_siren, commit 44c4b57), whose
# settings differ from the paper's text. Each value names where it was read; README "authors.yaml"
# lists what panomap cannot express. A GPU setting: `panomap bench paper` runs it on the CPU with
# 4096 surface points per iteration and the same ratios (see docs/benchmarks-log/quality.md "Paper tables").
#
# Units: the authors normalise KITTI 05 with fixed constants (dataio.py PointCloud,
# fix_coordiante: coord_max - coord_min = 311.139 + 241.779 = 552.918 m onto [-1, 1]), so one
# unit of their cube is 276.459 m. panomap's losses and sigmas are in metres; the values below are
# theirs converted at 276.459 m per unit. Their loss means run over the whole batch (on- and
# off-surface samples, half each) with zeros where a term does not apply; ours run over the
# points a term applies to, so those terms are halved (x 0.5).
data:
  min_range_m: 1.5
  max_range_m: 80.0
  remove_dynamic: true
model:
  save_dtype: float32
  encoding: fourier             # modules.py fourier_mapping: B (64 x 3) ~ N(0, 1) * scale
  fourier_sigma: 10.0           # semanticSIREN.scale = 10, in cycles per unit of their cube
  num_frequencies: 64           # semanticSIREN.m = 64 (they also append the raw xyz; we do not)
  hidden_dim: 256               # FCBlock(hidden_features=256, num_hidden_layers=3): the first
  num_hidden_layers: 4          # layer plus 3 hidden = 4 sine layers of 256 in panomap's count
  semantic_hidden_dim: 256      # decoder_label: the same FCBlock, 19 classes (we keep 20 with
  semantic_num_hidden_layers: 4 # class 0 never trained, which is the same thing)
  activation: sine              # model_type 'sine', w0 = 30, SIREN initialisation
sampling:
  ray_near_samples: 0           # the default ray samples are not in their code
  ray_free_samples: 0
  ray_behind_samples: 0
  ray_normal_correction: false
  keyframe_every: 1             # train_mul.py: every scan, in chunks of 10 (interval 10)
  surface_points_per_iter: 160000   # --batch_size 160000 on-surface samples
  instance_points_per_iter: 9000    # dataio: cars_point = 9000 car points per batch
  instance_train_ids: [1]       # car only (raw 10)
  instance_radius_m: 0.0        # the car points themselves, no vicinity
  off_surface_points_per_iter: null # off_surface_samples = on_surface_points
  # 75 % of the 160,000 (120,000) from all earlier points; panomap takes the old share of what
  # is left after the 9,000 car points: 120000 / 151000 = 0.7947.
  replay_old_fraction: 0.7947
  off_surface_global: 0.50      # uniform_sample = 0.5 x off in [-1, 1]^3
  off_surface_local: 0.27       # the rest, uniform in the current chunk's box
  off_surface_near: 0.23        # off_points_near_truth = 0.23 x off
  near_surface_sigma_m: 0.01382 # N(0, 0.00005) in their units x 276.459 m
  keyframe_voxel_size_m: null   # every return
  normal_knn: 20                # Open3D KNN(20) normals (they orient them to +z, we to the sensor)
  normal_radius_m: 10.0         # large: in effect KNN only, as theirs
  # Replay from *all* earlier points: integtxt.txt only ever grows. Quotas this large keep every
  # point (nothing is ever trimmed), i.e. unbounded.
  replay_voxel_size_m: 0.2
  replay_points_per_voxel: 1000000000
  replay_max_points: 1000000000000
loss:                           # loss_functions.py sdf_label
  gradient: analytic            # autograd, as theirs
  ray_weight: 0.0
  eikonal_points_per_iter: null # grad_constraint on every sample
  surface_weight: 18.086        # |sdf| x 1e4 per unit: 0.5 x 1e4 / 276.459 m
  off_surface_weight: 50.0      # exp(-1e2 |sdf|) x 1e2: 0.5 x 1e2
  off_surface_alpha_per_m: 0.36172  # 1e2 per unit / 276.459 m
  normal_weight: 5.0            # (1 - cos) x 1e1: 0.5 x 1e1
  eikonal_weight: 50.0          # | |grad| - 1 | x 5e1, over all samples as ours
  semantic_weight: 10.0         # cross-entropy x 1e1, over the labelled on-surface samples
train:
  # train_mul.py: 10 epochs per 10-scan chunk, an epoch being (all points so far) / 160,000
  # batches, so their steps per chunk grow with the map; panomap's schedule is per keyframe:
  # 10 steps per scan = 100 per chunk (the least faithful line here, see README).
  iterations_per_keyframe: 10
  final_iterations: 0
  learning_rate: 1.0e-4         # --lr 1e-4 (Adam; they clip the gradient norm at 1, we do not)
  checkpoint_every_keyframes: 10
  device: auto
  export_points_voxel_m: null   # every replay point stays in the map
mesh:                           # the previous default's grid and mask (a global MLP's surface)
  resolution_m: 0.2
  mask_distance_m: 0.5
  min_confidence: 0.0           # the paper meshes every cell near the map: no confidence cut
