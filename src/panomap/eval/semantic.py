"""Semantic segmentation quality: per-class IoU and mIoU over the 19 SemanticKITTI classes.

IoU_c = TP_c / (TP_c + FP_c + FN_c) over ground-truth points whose train id is not 0 (ignored).
The mean runs over the classes that occur in the ground truth; a class that is predicted but
absent from the ground truth still lowers the IoU of the classes it was confused with.
"""

from __future__ import annotations

import numpy as np

from panomap.io.labels import NUM_TRAIN_CLASSES, TRAIN_NAMES


def confusion_matrix(gt: np.ndarray, pred: np.ndarray, num_classes: int = NUM_TRAIN_CLASSES
                     ) -> np.ndarray:
    """(C, C) counts, rows = ground truth, columns = prediction; gt 0 is left out."""
    gt = np.asarray(gt, dtype=np.int64)
    pred = np.asarray(pred, dtype=np.int64)
    keep = gt != 0
    idx = gt[keep] * num_classes + pred[keep]
    return np.bincount(idx, minlength=num_classes**2).reshape(num_classes, num_classes)


def miou(gt: np.ndarray, pred: np.ndarray) -> dict:
    """``miou`` (fraction), ``per_class`` {name: IoU} and ``num_points`` of a labelling."""
    cm = confusion_matrix(gt, pred)
    tp = np.diag(cm).astype(np.float64)
    fp = cm.sum(axis=0) - tp
    fn = cm.sum(axis=1) - tp
    present = cm.sum(axis=1) > 0
    present[0] = False
    iou = np.where(present, tp / np.maximum(tp + fp + fn, 1), np.nan)
    per_class = {TRAIN_NAMES[c]: float(iou[c]) for c in range(1, len(iou)) if present[c]}
    return {
        "miou": float(np.nanmean(iou[1:])) if present.any() else None,
        "per_class": per_class,
        "num_points": int(cm.sum()),
        "accuracy": float(tp.sum() / max(cm.sum(), 1)),
    }


# The authors' evaluation.py (liangyongshi/city_siren, iou_out) deletes the rows and columns of
# train ids 0 (unlabelled), 7 (bicyclist) and 8 (motorcyclist) from the 20 x 20 confusion matrix
# and averages the IoU of the 17 classes left, whether they occur or not: an absent class that
# is never predicted scores 0 / (0 + 1e-15) = 0 and still counts in the mean. Points labelled or
# predicted 0, 7 or 8 drop out entirely (their row/column is gone), so they are neither hits nor
# misses of the other classes.
PAPER_DROPPED_CLASSES = (0, 7, 8)


def miou_paper(gt: np.ndarray, pred: np.ndarray) -> dict:
    """The paper's mIoU: IoU of the 17 classes other than 0, 7, 8, averaged over all 17."""
    gt = np.asarray(gt, dtype=np.int64)
    pred = np.asarray(pred, dtype=np.int64)
    n = NUM_TRAIN_CLASSES
    cm = np.bincount(gt * n + pred, minlength=n * n).reshape(n, n)
    keep = [c for c in range(n) if c not in PAPER_DROPPED_CLASSES]
    cm = cm[np.ix_(keep, keep)]
    tp = np.diag(cm).astype(np.float64)
    union = cm.sum(axis=0) + cm.sum(axis=1) - tp
    iou = tp / (union + 1e-15)
    return {
        "miou": float(iou.mean()),
        "num_classes": len(keep),
        "num_present": int((cm.sum(axis=1) > 0).sum()),
        "per_class": {TRAIN_NAMES[c]: float(v) for c, v in zip(keep, iou, strict=True)},
        "dropped_classes": [TRAIN_NAMES[c] for c in PAPER_DROPPED_CLASSES],
    }
