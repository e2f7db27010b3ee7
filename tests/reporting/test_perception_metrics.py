"""BEV semantic mIoU and detection recall at 2 m on toy arrays."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.evaluation.perception_metrics import (
    PerceptionCounts,
    bev_confusion,
    bev_miou,
    detection_matches,
    detection_recall,
    iou_per_class,
    mean_iou,
)


def _logits(classes: np.ndarray, num_classes: int = 7) -> np.ndarray:
    """One-hot logits (B, C, H, W) whose argmax is ``classes (B, H, W)``."""
    return np.moveaxis(np.eye(num_classes)[classes], -1, 1)


def test_perfect_bev_prediction():
    target = np.random.default_rng(0).integers(0, 7, size=(2, 32, 64))
    assert bev_miou(_logits(target), target) == 1.0


def test_miou_by_hand():
    target = np.zeros((1, 32, 64), dtype=np.uint8)
    target[0, :, 32:] = 1  # right half road
    predicted = np.zeros((1, 32, 64), dtype=np.int64)
    predicted[0, :, 48:] = 1  # a quarter predicted road, the rest background
    ious = iou_per_class(bev_confusion(_logits(predicted), target))
    # background: 1024 px hit of a 1536 px union; road: 512 of 1024; classes 2..6 absent: NaN
    assert ious[0] == pytest.approx(1024 / 1536) and ious[1] == pytest.approx(0.5)
    assert np.isnan(ious[2:]).all()
    assert bev_miou(_logits(predicted), target) == pytest.approx((1024 / 1536 + 0.5) / 2)


def test_confusion_sums_over_batches():
    rng = np.random.default_rng(1)
    target, predicted = rng.integers(0, 7, size=(2, 4, 32, 64))
    whole = bev_confusion(_logits(predicted), target)
    parts = bev_confusion(_logits(predicted[:1]), target[:1]) + bev_confusion(
        _logits(predicted[1:]), target[1:]
    )
    assert (whole == parts).all() and whole.sum() == 4 * 32 * 64
    assert mean_iou(whole) == bev_miou(_logits(predicted), target)


def test_bev_shapes_are_checked():
    with pytest.raises(ValueError, match="expected"):
        bev_confusion(np.zeros((1, 7, 32, 64)), np.zeros((1, 64, 32)))


def _boxes(*centres) -> np.ndarray:
    boxes = np.zeros((1, 4, 5))
    boxes[0, : len(centres), :2] = centres
    boxes[0, :, 3:] = (4.5, 1.9)
    return boxes


def test_detection_recall_at_2_m():
    targets = _boxes((0.0, 0.0), (10.0, 0.0), (20.0, 0.0))
    valid = np.array([[1, 1, 0, 0]])  # the third box is padding
    predicted = _boxes((0.5, 0.0), (10.0, 3.0), (20.0, 0.0), (0.0, 0.5))
    existence = np.array([[0.9, 0.9, 0.9, 0.4]])
    # (0.5, 0) finds the first; (10, 3) is 3 m off; (20, 0) matches only padding; (0, 0.5) is unsure
    assert detection_matches(predicted, existence, targets, valid) == (1, 2)
    assert detection_recall(predicted, existence, targets, valid) == 0.5
    assert np.isnan(detection_recall(predicted, existence, targets, np.zeros((1, 4))))


def test_matching_is_one_to_one_closest_first():
    targets = _boxes((0.0, 0.0), (1.5, 0.0))
    valid = np.array([[1, 1, 0, 0]])
    one = _boxes((1.0, 0.0))
    assert detection_matches(one, np.array([[0.9, 0, 0, 0]]), targets, valid) == (1, 2)
    # closest pair first: (1, 0) goes to the vehicle at 1.5 (0.5 m), leaving (-1, 0) for the one at 0
    two = _boxes((1.0, 0.0), (-1.0, 0.0))
    assert detection_matches(two, np.array([[0.9, 0.9, 0, 0]]), targets, valid) == (2, 2)


def test_perception_counts_pool_batches_before_dividing():
    """Dataset-wide figures come from counts summed over batches, not from averaged batch figures."""
    counts = PerceptionCounts(("background", "road"))
    target = np.zeros((1, 2, 2), dtype=np.uint8)
    target[0, 0, :] = 1
    logits = np.zeros((1, 2, 2, 2))
    logits[0, 1, 0, :] = 1.0  # road exactly where it is
    boxes = np.zeros((1, 3, 5))
    boxes[0, :2, :2] = [[10.0, 0.0], [20.0, 5.0]]
    valid = np.array([[1, 1, 0]])
    found = {"bev_semantic_logits": logits, "agent_boxes": boxes, "agent_logits": np.full((1, 3), 5.0)}
    missed = {**found, "agent_logits": np.full((1, 3), -5.0)}  # existence below 0.5: nothing detected
    batch = {"bev_semantic": target, "agent_boxes": boxes, "agent_valid": valid}
    counts.add(found, batch)
    counts.add(missed, batch)
    result = counts.result()
    assert result["bev_miou"] == 1.0 and result["bev_iou"] == {"background": 1.0, "road": 1.0}
    assert result["vehicles"] == 4 and result["detection_recall_2m"] == 0.5
