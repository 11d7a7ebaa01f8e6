"""The two memory figures add up to the bytes that are actually saved."""

from __future__ import annotations

from panomap import Run
from panomap.config import Config, with_overrides
from panomap.scene.memory import map_memory
from panomap.scene.model import model_bytes
from panomap.scene.scene_map import SceneMap

SHORT = {"train": {"iterations_per_keyframe": 2, "final_iterations": 4},
         "data": {"max_scans": 4}}


def test_query_map_and_mapping_state_match_the_saved_files(tiny_city, tmp_path) -> None:
    cfg = with_overrides(Config(), "test", **SHORT)
    run = Run.create(tmp_path / "run", config=cfg, data=tiny_city, latest=False)
    summary = run.train(progress=False)
    scene = SceneMap.load(run.root)
    mem = map_memory(scene, scene.stats)
    assert mem["query_map_bytes"] == summary["query_map_bytes"]
    assert mem["mapping_state_bytes"] == summary["mapping_state_bytes"]
    assert mem["model_bytes"] < 3_000_000  # 2^16 rows x 10 levels x 2 features in float16
    model_file = run.scene_model.stat().st_size
    # The file holds the query map plus headers and the training summary: a few kB, not MB.
    assert 0 <= model_file - mem["query_map_bytes"] < 64_000
    # The checkpoint keeps the weights in float32 (not the query map's float16) and no thinned
    # mesher points, but everything else of the mapping state: replay memory and optimiser.
    expected = (mem["mapping_state_bytes"] - mem["map_points_bytes"] - mem["model_bytes"]
                + model_bytes(scene.model, "float32"))
    # (+ up to 5 %: a container that pickles numpy arrays stores their bytes less compactly)
    assert abs(run.checkpoint.stat().st_size - expected) < 64_000 + 0.05 * expected
