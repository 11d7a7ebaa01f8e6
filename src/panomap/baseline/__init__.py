"""Baselines that panomap is compared against (an Open3D TSDF, our stand-in for Voxblox)."""
