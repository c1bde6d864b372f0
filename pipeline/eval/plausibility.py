"""Running tallies of physical plausibility: Col_obj, Col_scene, floating objects, size
plausibility, the size distribution distance and accuracy by graph size (see
:mod:`pipeline.eval.metrics`)."""
from __future__ import annotations

import numpy as np

from . import metrics


class PlausibilityTally:
    """Running sums of the plausibility columns of one kind of output (raw or delivered).

    ``buckets``: graph sizes ``(lo, hi)`` (objects) that accuracy is reported by.
    """

    def __init__(self, buckets=((2, 4), (5, 8), (9, 14), (15, 20))):
        self.buckets = tuple(buckets)
        self.objects = self.colliding = self.scenes = self.colliding_scenes = 0
        self.plausible = self.floating = 0
        self.wall_objects = self.at_wall = 0
        self.sizes: dict[str, list] = {}
        self.by_size: dict[str, list[int]] = {}

    def add(self, boxes, bins, classes, exempt, ranges, min_fraction,
            ceiling: float | None = None, room_size=None) -> None:
        """One layout: ``boxes (O, 6)``, ``bins (O,)``, ``classes`` (O names), ``exempt (O, O)``
        pairs allowed to overlap, the size ``ranges`` (or None), the collision threshold, the
        room's ``ceiling`` height (hanging lamps must reach it; None: not judged) and its
        ``room_size`` ``(X, Y, Z)`` (wall furniture must stand against a wall; None: not
        judged)."""
        hit = metrics.objects_in_collision(boxes, bins, exempt=exempt, min_fraction=min_fraction)
        self.objects += len(hit)
        self.colliding += int(hit.sum())
        self.scenes += 1
        self.colliding_scenes += int(hit.any())
        self.floating += int(metrics.unsupported_objects(boxes, bins, classes,
                                                         ceiling=ceiling).sum())
        if ranges is not None:
            self.plausible += int(metrics.sizes_plausible(classes, boxes, ranges).sum())
        if room_size is not None:
            judged, against = metrics.backs_to_wall(classes, boxes, bins, room_size)
            self.wall_objects += int(judged.sum())
            self.at_wall += int(against.sum())
        for cls, size in zip(classes, boxes[:, 3:] - boxes[:, :3]):
            self.sizes.setdefault(cls, []).append(size)

    def add_accuracy(self, num_objects: int, satisfied: np.ndarray) -> None:
        key = size_bucket(num_objects, self.buckets)
        tally = self.by_size.setdefault(key, [0, 0])
        tally[0] += int(np.sum(satisfied))
        tally[1] += len(satisfied)

    def summary(self, reference_sizes: dict, with_sizes: bool) -> dict:
        """The columns; None where a value is undefined (nothing counted, too few objects), so
        that results compare equal and serialize to JSON as null."""
        def frac(a, b):
            return a / b if b else None

        distance = metrics.size_distribution_distance(self.sizes, reference_sizes)
        return {
            "col_obj": frac(self.colliding, self.objects),
            "col_scene": frac(self.colliding_scenes, self.scenes),
            "floating": frac(self.floating, self.objects),
            "at_wall": frac(self.at_wall, self.wall_objects),
            "size_plausible": frac(self.plausible, self.objects) if with_sizes else None,
            "size_distance": None if not np.isfinite(distance) else distance,
            "accuracy_by_size": {k: frac(*v) for k, v in sorted(self.by_size.items())},
        }


def size_bucket(num_objects: int, buckets) -> str:
    """The ``"lo-hi"`` label of the bucket holding ``num_objects`` ("1" or ">max" outside)."""
    for lo, hi in buckets:
        if lo <= num_objects <= hi:
            return f"{lo}-{hi}"
    return "1" if num_objects < 2 else f">{buckets[-1][1]}"
