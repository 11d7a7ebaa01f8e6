"""Property tests of panomap's own files: config YAML, both instances.json, and run folders
(scene model, checkpoint, config.yaml, run.json) whose bytes or structure were tampered with."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
import yaml
from fuzz_helpers import FUZZ, JSON, copied_run, mutate, reads_or_names, scratch
from hypothesis import given
from hypothesis import strategies as st

from panomap.config import Config, load_config
from panomap.instance.instances_json import read_completed, read_truth
from panomap.scene.checkpoint import CHECKPOINT_NAME, SCENE_MODEL_NAME


def _field_names() -> dict[str, list[str]]:
    return {name: list(f.annotation.model_fields) for name, f in Config.model_fields.items()}


@FUZZ
@given(st.data())
def test_config_yaml(data):
    fields = _field_names()
    section = st.sampled_from([*fields, "trian", "", "0"])
    doc = data.draw(st.dictionaries(section, st.one_of(
        st.dictionaries(st.sampled_from(sum(fields.values(), []) + ["bogus_m"]), JSON,
                        max_size=4), JSON), max_size=4))
    text = yaml.safe_dump(doc)
    raw = mutate(text.encode(), data.draw) if data.draw(st.booleans()) else text.encode()
    if data.draw(st.integers(0, 9)) == 0:  # YAML that would build Python objects if unsafe
        raw = b"train: !!python/object/apply:os.system ['touch /tmp/panomap_fuzz_pwned']\n"
    with scratch() as d:
        path = d / "cfg.yaml"
        path.write_bytes(raw)
        cfg = reads_or_names(lambda: load_config(path), path)
        assert cfg is None or isinstance(cfg, Config)
    assert not Path("/tmp/panomap_fuzz_pwned").exists()


def _completed_doc(draw) -> dict:
    car = {"instance_id": 7, "num_points": 120, "center_m": [1.0, 2.0, 0.7],
           "size_m": [4.2, 1.8, 1.5], "yaw_rad": 0.3, "fit_loss": 0.01, "flipped": False,
           "mesh": "7.ply"}
    for key in draw(st.lists(st.sampled_from(sorted(car)), max_size=3)):
        car[key] = draw(JSON | st.sampled_from(["../../../etc/passwd", "/abs.ply", "a/b.ply",
                                                 "..", -1, 2**40, [1, 2], [float("nan")] * 3]))
    return {"prior": "p", "cars": [car], "skipped_sparse": {}, "failed": [], "min_points": 50}


@FUZZ
@given(st.data())
def test_instances_json_of_a_run(data):
    doc = _completed_doc(data.draw) if data.draw(st.booleans()) else data.draw(JSON)
    raw = json.dumps(doc).encode()
    raw = mutate(raw, data.draw) if data.draw(st.booleans()) else raw
    with scratch() as d:
        path = d / "instances.json"
        path.write_bytes(raw)
        out = reads_or_names(lambda: read_completed(path), path)
        if out is not None:
            for car in out["cars"]:
                assert (path.parent / car["mesh"]).resolve().parent == path.parent.resolve()
                assert isinstance(car["instance_id"], int) and car["instance_id"] >= 0


@FUZZ
@given(st.data())
def test_instances_json_of_the_ground_truth(data):
    entry = {"instance_id": 3, "semantic": 10, "center_m": [0, 0, 0], "size_m": [4, 2, 1.5],
             "yaw_rad": 0.0, "car_type": "sedan", "car_seed": 1, "mesh": "cars/3.ply"}
    key = data.draw(st.sampled_from(sorted(entry)))
    entry[key] = data.draw(JSON | st.sampled_from(["../x.ply", "/etc/passwd", "cars/../../x",
                                                   "link/x.ply"]))
    doc = data.draw(st.sampled_from([[entry], entry, [entry, entry], []]))
    with scratch() as d:
        (d / "gt").mkdir()
        (d / "gt" / "link").symlink_to(d)  # a link out of the ground-truth folder
        path = d / "gt" / "instances.json"
        path.write_text(json.dumps(doc))
        truth = reads_or_names(lambda: read_truth(path), path)
        for car in (truth or {}).values():
            assert car["mesh_path"].resolve().is_relative_to((d / "gt").resolve())


def _retree(path: Path, draw) -> None:
    """Replace one node of the file's JSON structure with arbitrary JSON (arrays kept)."""
    from safetensors import safe_open
    from safetensors.numpy import save

    with safe_open(str(path), framework="numpy") as fh:
        meta = fh.metadata()
        arrays = {k: fh.get_tensor(k) for k in fh.keys()}  # noqa: SIM118
    doc = json.loads(meta["panomap"])
    node, keys = doc["tree"], []
    while isinstance(node, dict) and node and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(node)))
        keys.append(key)
        node = node[key]
    target = doc["tree"]
    for key in keys[:-1]:
        target = target[key]
    value = draw(JSON | st.sampled_from([{"__tensor__": "t0"}, {"__tensor__": "nope"},
                                         {"__tuple__": 5}, {"__items__": [[[1], 2]]}]))
    if keys:
        target[keys[-1]] = value
    else:
        doc["tree"] = value
    path.write_bytes(save(arrays, metadata={"panomap": json.dumps(doc)}))


@FUZZ
@given(st.data())
def test_run_folders(street_run, data):
    from helpers import StreetDataset

    from panomap.run import Run
    from panomap.scene import SceneMap
    from panomap.scene.trainer import Trainer

    with copied_run(street_run) as run:
        name = data.draw(st.sampled_from([SCENE_MODEL_NAME, CHECKPOINT_NAME, "config.yaml",
                                          "run.json"]))
        path = run / name
        if name.endswith(".safetensors") and data.draw(st.booleans()):
            _retree(path, data.draw)
        elif path.exists():
            path.write_bytes(mutate(path.read_bytes(), data.draw))
        else:
            path.write_bytes(data.draw(st.binary(max_size=64)))
        if name == SCENE_MODEL_NAME:
            scene = reads_or_names(lambda: SceneMap.load(run), path)
            if scene is not None:
                assert scene.sdf(np.zeros((2, 3))).shape == (2,)
        elif name == CHECKPOINT_NAME:
            trainer = Trainer(Run(street_run).config, StreetDataset(num_scans=2, beams=8,
                                                                  azimuths=90),
                              run.parent / "out", torch.device("cpu"))
            reads_or_names(lambda: trainer.load_checkpoint(path, force=True), path)
        elif name == "config.yaml":
            reads_or_names(lambda: Run.open(run).config, path)
        else:
            found = reads_or_names(lambda: Run.open(run).data_path, path)
            assert found is None or isinstance(found, Path)


@FUZZ
@given(st.data())
def test_config_yaml_nested_or_with_repeated_keys(data):
    """Deep nesting (issue 30: a RecursionError) and repeated keys (silently the last one):
    a config within the bounds loads, anything else is named."""
    depth = data.draw(st.integers(1, 3000))
    nested = data.draw(st.sampled_from(["[" * depth + "]" * depth,
                                        "{a: " * depth + "1" + "}" * depth]))
    key = data.draw(st.sampled_from(["seed", "learning_rate", "num_threads"]))
    repeat = data.draw(st.booleans())
    text = (f"train:\n  {key}: 1\n" + (f"  {key}: 2\n" if repeat else "")
            + f"extra: {nested}\n")
    with scratch() as d:
        path = d / "cfg.yaml"
        path.write_text(text)
        assert reads_or_names(lambda: load_config(path), path) is None  # 'extra' is unknown
        path.write_text(f"train:\n  {key}: 1\n" + (f"  {key}: 2\n" if repeat else ""))
        cfg = reads_or_names(lambda: load_config(path), path)
        assert (cfg is None) == repeat
