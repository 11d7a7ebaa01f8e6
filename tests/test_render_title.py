"""`render` names what it draws: a map made without labels is no "semantic mesh"."""

from __future__ import annotations

import numpy as np

from panomap.viz.render import mesh_title


def test_a_label_less_mesh_is_titled_geometry():
    assert mesh_title(np.zeros(5, np.uint8), "RUN") == "geometry mesh: RUN"
    assert mesh_title(np.array([0, 0, 9], np.uint8), "RUN") == "semantic mesh: RUN"
