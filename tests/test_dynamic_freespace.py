"""Label-free removal of moving objects: the free-space test against the simulator's labels of
moving cars and people, the dataset that applies it, and what `map` says about it."""

from __future__ import annotations

import shutil

import numpy as np

from panomap.config import Config
from panomap.dynamic.filtered import FreeSpaceFiltered, without_moving_objects
from panomap.dynamic.freespace import FreeSpaceTest, moving_masks
from panomap.io import open_dataset

SCANS = 6


def _moving(semantic: np.ndarray) -> np.ndarray:
    return (semantic >= 252) & (semantic <= 259)  # SemanticKITTI's moving classes


def test_free_space_finds_the_moving_objects_and_keeps_the_parked_cars(tiny_city):
    data = open_dataset(tiny_city)
    scans = [data[i] for i in range(SCANS)]
    test = FreeSpaceTest.from_config(Config().data)
    masks = moving_masks([s.points for s in scans], data.poses[:SCANS], test)
    pred = np.concatenate(masks)
    sem = np.concatenate([s.semantic for s in scans])
    truth = _moving(sem)
    assert truth.sum() > 10_000  # the tiny city has cars driving through it
    hit = (pred & truth).sum()
    assert hit / truth.sum() > 0.85 and hit / pred.sum() > 0.98  # recall, precision
    assert pred[sem == 10].mean() < 0.01  # parked cars (raw 10) block the later rays: kept
    # Without the other scans' poses the test is meaningless: all at the first pose, the drive's
    # motion looks like free space everywhere, and much of the static world is removed.
    still = moving_masks([s.points for s in scans], np.repeat(data.poses[:1], SCANS, 0), test)
    assert np.concatenate(still)[~truth].mean() > 10 * pred[~truth].mean() + 0.01


def test_the_filtered_dataset_drops_what_the_test_finds(tiny_city, tmp_path):
    data = open_dataset(tiny_city)
    cfg = Config().data
    assert without_moving_objects(data, cfg) is data  # labelled: the labels say what moves
    bare = tmp_path / "bare"  # the same scans and poses, no labels
    shutil.copytree(tiny_city / "sequences", bare / "sequences",
                    ignore=shutil.ignore_patterns("labels"))
    unlabelled = open_dataset(bare)
    filtered = without_moving_objects(unlabelled, cfg)
    assert isinstance(filtered, FreeSpaceFiltered) and unlabelled.num_labelled() == 0
    masks = moving_masks([data[i].points for i in range(len(data))], data.poses,
                         FreeSpaceTest.from_config(cfg))
    for i in (0, 3, 5):
        assert masks[i].sum() > 0 and len(filtered[i]) == len(data[i]) - masks[i].sum()
        np.testing.assert_array_equal(filtered[i].points, data[i].points[~masks[i]])
    assert filtered.removed_points() == sum(int(masks[i].sum()) for i in (0, 3, 5))
    off = cfg.model_copy(update={"free_space_removal": False})
    assert without_moving_objects(unlabelled, off) is unlabelled
