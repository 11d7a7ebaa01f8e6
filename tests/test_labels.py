"""The SemanticKITTI class table against the published semantic-kitti.yaml facts."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.io import labels
from panomap.io.semantic_kitti import SemanticKittiSequence


def test_table_shape_and_training_classes():
    assert len(labels.RAW_CLASSES) == 34
    assert labels.NUM_TRAIN_CLASSES == 20 and len(labels.TRAIN_NAMES) == 20
    assert labels.TRAIN_NAMES[0] == "unlabeled"
    assert labels.TRAIN_NAMES[1:5] == ("car", "bicycle", "motorcycle", "truck")
    assert labels.TRAIN_NAMES[9] == "road" and labels.TRAIN_NAMES[19] == "traffic-sign"
    # Every training class 1..19 is reached by at least one raw id.
    reached = {c.train_id for c in labels.RAW_CLASSES.values()}
    assert reached == set(range(20))


@pytest.mark.parametrize(
    ("raw", "train"),
    [(0, 0), (1, 0), (10, 1), (13, 5), (16, 5), (40, 9), (44, 10), (52, 0), (60, 9), (70, 15),
     (81, 19), (99, 0), (252, 1), (253, 7), (254, 6), (255, 8), (256, 5), (257, 5), (258, 4),
     (259, 5)],
)
def test_learning_map(raw, train):
    assert labels.to_train_ids(np.array([raw]))[0] == train


def test_moving_classes_map_to_static_and_are_flagged():
    moving = np.arange(252, 260)
    assert labels.is_moving(moving).all()
    assert not labels.is_moving(np.array([0, 1, 10, 30, 40, 99])).any()
    statics = {252: 10, 253: 31, 254: 30, 255: 32, 256: 16, 257: 13, 258: 18, 259: 20}
    for mov, static in statics.items():
        assert labels.RAW_CLASSES[mov].train_id == labels.RAW_CLASSES[static].train_id
        assert labels.RAW_CLASSES[mov].name == "moving-" + labels.RAW_CLASSES[static].name
    dyn = labels.is_dynamic_or_outlier(np.array([0, 1, 10, 252, 259]))
    np.testing.assert_array_equal(dyn, [False, True, False, True, True])


def test_colours_are_rgb():
    # semantic-kitti.yaml stores BGR: car is [245, 150, 100], so RGB is (100, 150, 245).
    np.testing.assert_array_equal(labels.raw_colors(np.array([10, 40])), [[100, 150, 245],
                                                                            [255, 0, 255]])
    np.testing.assert_array_equal(labels.train_colors(np.array([15])), [[0, 175, 0]])


def test_unknown_ids():
    np.testing.assert_array_equal(labels.unknown_raw_ids(np.array([0, 2, 10, 300, 2])), [2, 300])
    assert labels.all_known(np.array(list(labels.RAW_CLASSES), np.uint16))
    assert not labels.all_known(np.array([0, 10, 300], np.uint16))
    with pytest.raises(ValueError, match=r"\[2\]"):
        labels.to_train_ids(np.array([10, 2]))
    assert labels.raw_name(50) == "building" and labels.raw_name(7) == "unknown(7)"


def test_real_labels_are_all_known(kitti_mini):
    seq = SemanticKittiSequence(kitti_mini)
    train = labels.to_train_ids(seq[0].semantic)
    assert train.dtype == np.uint8 and train.max() <= 19
    # 4234 car points (raw 10) and no moving car: train id 1 counts exactly the cars.
    assert int((train == 1).sum()) == 4234
    assert int(labels.is_moving(seq[0].semantic).sum()) == 88  # the moving motorcyclist
