"""Mesh extraction: the paper's anisotropic grid, coarse-to-fine marching cubes, colours, PLY."""
