# The default preset: Config() with nothing changed. Its values are the section classes' own
# defaults (src/panomap/config/mapping.py and stages.py), so this file sets nothing; every other
# config file lists what differs from them. `panomap config dump` shows all fields.
#
# A multi-resolution hash grid (10 levels, 3.2 m to 0.1 m cells, 2^16 rows of 2 features each,
# saved in half precision) under a 2x64 SDF MLP and a 2x64 semantic MLP, trained with
# SHINE/PIN-SLAM-style ray samples (a BCE against the projective distance near, in front of and
# behind each hit) and a finite-difference eikonal term; the paper's three-layer off-surface
# samples feed the eikonal term. One return per 10 cm voxel per keyframe; a bounded replay
# memory (2 points per 20 cm voxel, at most 1,000,000); 8 steps per keyframe and 240 over the
# replay memory at the end; meshed at 0.1 m, only within 0.2 m of a map point. See BENCHMARKS.md
# "Quality" for what each part buys. configs/cpu_fourier.yaml is the previous default,
# configs/paper.yaml the paper's setting.
{}
