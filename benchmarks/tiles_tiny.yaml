# A short two-tile run of the tiny city (docs/benchmarks-log/scale.md); merged onto cpu.yaml.
model: {num_frequencies: 32, hidden_dim: 64, num_hidden_layers: 3, semantic_hidden_dim: 64, semantic_num_hidden_layers: 2}
sampling: {keyframe_every: 3, surface_points_per_iter: 2048, instance_points_per_iter: 256, off_surface_points_per_iter: 2048, keyframe_voxel_size_m: 0.1, replay_points_per_voxel: 2}
loss: {eikonal_points_per_iter: 512}
train: {iterations_per_keyframe: 3, final_iterations: 60, learning_rate: 1.0e-3, num_threads: 1, device: cpu}
mesh: {resolution_m: 0.4}
eval: {num_sample_points: 100000, miou_max_points: 50000}
tiles: {origin_m: [0.0, -20.0]}
