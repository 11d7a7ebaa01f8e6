"""Instance representation: a DeepSDF-style category prior that completes partially seen cars.

shapes (training meshes) -> sdf_samples (cached SDF samples) -> prior / train_prior (auto-decoder)
-> extract (car instances and boxes from labels) -> fit (MAP latent fit, marching cubes)
-> panoptic (cars into the scene mesh) -> evaluate (against the true car meshes).
"""
