"""How well a learned agent perceives: BEV semantic mIoU and vehicle detection recall.

Pure numpy functions over batched arrays (no torch: pass ``tensor.numpy()``). Both come in two steps, the
counts of one batch and the metric of summed counts, so that a dataset-wide figure is computed from counts
summed over batches rather than averaged per batch.
"""

from __future__ import annotations

import numpy as np

NUM_BEV_CLASSES = 7  # background, road, walkway, centreline, static objects, vehicles, pedestrians
DETECTION_RADIUS_M = 2.0
EXISTENCE_THRESHOLD = 0.5


def bev_confusion(logits: np.ndarray, target: np.ndarray, num_classes: int = NUM_BEV_CLASSES) -> np.ndarray:
    """Confusion counts ``(C, C)`` (row = target class, column = predicted class) of ``logits (B, C, H, W)``
    (argmax over C) against ``target (B, H, W)`` class ids."""
    logits = np.asarray(logits)
    target = np.asarray(target).astype(np.int64)
    if (
        logits.ndim != 4
        or logits.shape[1] != num_classes
        or target.shape != logits.shape[:1] + logits.shape[2:]
    ):
        raise ValueError(
            f"bev_confusion: logits {logits.shape} and target {target.shape}, expected (B, {num_classes}, H, W) "
            "and (B, H, W)"
        )
    predicted = logits.argmax(axis=1)
    pairs = target.reshape(-1) * num_classes + predicted.reshape(-1)
    return np.bincount(pairs, minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def iou_per_class(confusion: np.ndarray) -> np.ndarray:
    """IoU ``(C,)`` = TP / (TP + FP + FN) of each class; NaN for a class absent from both target and
    prediction."""
    confusion = np.asarray(confusion, dtype=np.float64)
    hits = np.diag(confusion)
    union = confusion.sum(axis=0) + confusion.sum(axis=1) - hits
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, hits / union, np.nan)


def mean_iou(confusion: np.ndarray) -> float:
    """Mean IoU over the classes present in target or prediction (NaN classes are left out)."""
    ious = iou_per_class(confusion)
    present = ~np.isnan(ious)
    return float(ious[present].mean()) if present.any() else float("nan")


def bev_miou(logits: np.ndarray, target: np.ndarray, num_classes: int = NUM_BEV_CLASSES) -> float:
    """mIoU of one batch: ``logits (B, 7, 32, 64)``, ``target (B, 32, 64)``."""
    return mean_iou(bev_confusion(logits, target, num_classes))


def detection_matches(
    predicted_boxes: np.ndarray,
    existence: np.ndarray,
    target_boxes: np.ndarray,
    target_valid: np.ndarray,
    radius_m: float = DETECTION_RADIUS_M,
    threshold: float = EXISTENCE_THRESHOLD,
) -> tuple[int, int]:
    """(found, total) ground-truth vehicles of a batch. ``predicted_boxes (B, Q, 5)`` and ``target_boxes
    (B, M, 5)`` are (x, y, heading, length, width); ``existence (B, Q)`` probabilities (sigmoid of the
    logits); ``target_valid (B, M)`` marks real rows. A vehicle is found when a prediction with existence
    above ``threshold`` has its centre within ``radius_m``; matching is greedy one-to-one, closest pairs
    first, within each sample."""
    predicted_boxes, existence = np.asarray(predicted_boxes), np.asarray(existence)
    target_boxes, target_valid = np.asarray(target_boxes), np.asarray(target_valid).astype(bool)
    if predicted_boxes.shape[:2] != existence.shape or target_boxes.shape[:2] != target_valid.shape:
        raise ValueError(
            f"detection_matches: boxes {predicted_boxes.shape} / existence {existence.shape}, targets "
            f"{target_boxes.shape} / valid {target_valid.shape}, expected (B, Q, 5) / (B, Q), (B, M, 5) / (B, M)"
        )
    found = 0
    for boxes, probability, targets, valid in zip(
        predicted_boxes, existence, target_boxes, target_valid, strict=True
    ):
        found += _greedy_matches(boxes[probability > threshold, :2], targets[valid, :2], radius_m)
    return found, int(target_valid.sum())


def _greedy_matches(predicted: np.ndarray, targets: np.ndarray, radius_m: float) -> int:
    """Number of one-to-one pairs within ``radius_m``, taking the closest remaining pair first."""
    if len(predicted) == 0 or len(targets) == 0:
        return 0
    distances = np.linalg.norm(targets[:, None, :] - predicted[None, :, :], axis=-1)
    target_used = np.zeros(len(targets), dtype=bool)
    predicted_used = np.zeros(len(predicted), dtype=bool)
    matches = 0
    for flat in np.argsort(distances, axis=None, kind="stable"):
        t, p = divmod(int(flat), len(predicted))
        if distances[t, p] > radius_m:
            break
        if not (target_used[t] or predicted_used[p]):
            target_used[t] = predicted_used[p] = True
            matches += 1
    return matches


def detection_recall(
    predicted_boxes: np.ndarray,
    existence: np.ndarray,
    target_boxes: np.ndarray,
    target_valid: np.ndarray,
    radius_m: float = DETECTION_RADIUS_M,
    threshold: float = EXISTENCE_THRESHOLD,
) -> float:
    """Recall of one batch (shapes as `detection_matches`); NaN without any ground-truth vehicle."""
    found, total = detection_matches(
        predicted_boxes, existence, target_boxes, target_valid, radius_m, threshold
    )
    return found / total if total else float("nan")


class PerceptionCounts:
    """Counts summed over batches, for a dataset-wide BEV mIoU and detection recall. ``add`` takes a
    learned agent's predictions (``bev_semantic_logits (B, 7, 32, 64)``, ``agent_boxes (B, 30, 5)``,
    ``agent_logits (B, 30)``) and targets (``bev_semantic (B, 32, 64)``, ``agent_boxes (B, 30, 5)``,
    ``agent_valid (B, 30)``) as numpy arrays."""

    def __init__(self, class_names: tuple[str, ...]):
        self.class_names = class_names
        self.confusion = np.zeros((len(class_names), len(class_names)), dtype=np.int64)
        self.found = self.total = 0

    def add(self, predictions, targets) -> None:
        self.confusion += bev_confusion(
            predictions["bev_semantic_logits"], targets["bev_semantic"], len(self.class_names)
        )
        existence = 1.0 / (1.0 + np.exp(-np.asarray(predictions["agent_logits"], dtype=np.float64)))
        found, total = detection_matches(
            predictions["agent_boxes"], existence, targets["agent_boxes"], targets["agent_valid"]
        )
        self.found, self.total = self.found + found, self.total + total

    def result(self) -> dict:
        """``{"bev_miou", "bev_iou": {class: IoU}, "detection_recall_2m", "vehicles"}``."""
        ious = iou_per_class(self.confusion)
        return {
            "bev_miou": mean_iou(self.confusion),
            "bev_iou": {name: float(iou) for name, iou in zip(self.class_names, ious, strict=True)},
            "detection_recall_2m": self.found / self.total if self.total else float("nan"),
            "vehicles": self.total,
        }


__all__ = [
    "PerceptionCounts",
    "DETECTION_RADIUS_M",
    "EXISTENCE_THRESHOLD",
    "NUM_BEV_CLASSES",
    "bev_confusion",
    "bev_miou",
    "detection_matches",
    "detection_recall",
    "iou_per_class",
    "mean_iou",
]
