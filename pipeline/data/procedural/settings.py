"""The generator's knobs: the size catalogue, :class:`GeneratorSettings`, seeding."""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, fields

import numpy as np

from ...errors import InputError
from ...graph import vocab


# Bump when the rules change: cached datasets made by another version are regenerated.
GENERATOR_VERSION = "bedroom-2"

_NB = vocab.NUM_ANGLE_BINS
_COS = [math.cos(k * 2 * math.pi / _NB) for k in range(_NB)]
_SIN = [math.sin(k * 2 * math.pi / _NB) for k in range(_NB)]
for _k in range(_NB):  # exact zeros at the axis bins, so wall-aligned footprints are exact
    _COS[_k] = round(_COS[_k], 15) if abs(_COS[_k]) > 1e-12 else 0.0
    _SIN[_k] = round(_SIN[_k], 15) if abs(_SIN[_k]) > 1e-12 else 0.0

# ------------------------------------------------------------------------- size catalogue
# Real-world size ranges per class, metres: width (local x, across the front), depth (local y,
# front to back), height. A class may have several variants (weight, width, depth, height);
# depth None = round/square (depth equals width). Sources: common furniture catalogue sizes.
_SIZES: dict[str, tuple[tuple[float, tuple, tuple | None, tuple], ...]] = {
    "double_bed": ((0.75, (1.40, 1.90), (1.95, 2.20), (0.85, 1.10)),   # with headboard
                   (0.25, (1.40, 1.90), (1.95, 2.20), (0.45, 0.70))),  # low / platform bed
    "single_bed": ((0.70, (0.90, 1.20), (1.90, 2.10), (0.75, 1.00)),
                   (0.30, (0.90, 1.20), (1.90, 2.10), (0.40, 0.60))),
    "kids_bed": ((0.80, (0.80, 1.00), (1.60, 2.00), (0.55, 1.00)),
                 (0.20, (0.90, 1.05), (1.90, 2.05), (1.50, 1.80))),    # bunk / loft bed
    "nightstand": ((1.0, (0.40, 0.60), (0.35, 0.50), (0.45, 0.65)),),
    "wardrobe": ((0.5, (0.80, 1.40), (0.55, 0.65), (1.90, 2.40)),
                 (0.5, (1.40, 2.40), (0.55, 0.65), (1.90, 2.40))),
    "dressing_table": ((0.6, (0.80, 1.40), (0.40, 0.55), (0.72, 0.80)),   # plain top
                       (0.4, (0.80, 1.30), (0.40, 0.55), (1.20, 1.60))),  # with mirror
    "dressing_chair": ((1.0, (0.40, 0.50), (0.40, 0.50), (0.75, 0.95)),),
    "stool": ((1.0, (0.30, 0.45), None, (0.40, 0.50)),),
    "desk": ((1.0, (1.00, 1.60), (0.50, 0.75), (0.72, 0.78)),),
    "chair": ((1.0, (0.42, 0.60), (0.45, 0.60), (0.80, 1.05)),),
    "bookshelf": ((1.0, (0.60, 1.20), (0.25, 0.40), (1.20, 2.10)),),
    "shelf": ((1.0, (0.60, 1.60), (0.25, 0.40), (0.40, 1.20)),),
    "cabinet": ((1.0, (0.50, 1.60), (0.40, 0.55), (0.70, 1.30)),),
    "children_cabinet": ((1.0, (0.60, 1.20), (0.35, 0.50), (0.60, 1.20)),),
    "tv_stand": ((1.0, (1.20, 2.00), (0.35, 0.50), (0.40, 0.60)),),
    "television": ((1.0, (0.80, 1.45), (0.06, 0.25), (0.50, 0.90)),),  # height from width
    "table_lamp": ((1.0, (0.20, 0.40), None, (0.35, 0.65)),),
    "ceiling_lamp": ((1.0, (0.30, 0.80), None, (0.08, 0.30)),),
    "pendant_lamp": ((1.0, (0.20, 0.80), None, (0.30, 1.00)),),
    "armchair": ((1.0, (0.65, 0.95), (0.70, 0.95), (0.70, 1.05)),),
    "sofa": ((1.0, (1.40, 2.20), (0.75, 0.95), (0.70, 0.95)),),
    "coffee_table": ((0.7, (0.80, 1.20), (0.45, 0.70), (0.35, 0.50)),
                     (0.3, (0.50, 0.80), None, (0.35, 0.50))),
    "table": ((0.5, (0.40, 0.60), None, (0.50, 0.65)),          # side table
              (0.5, (0.60, 1.20), (0.60, 0.80), (0.70, 0.78))),  # small table
    "rug": ((1.0, (1.20, 3.00), (1.60, 3.50), (0.01, 0.02)),),
    "plant": ((1.0, (0.30, 0.60), None, (0.50, 1.80)),),       # floor plant
}
_SMALL_PLANT = ((0.12, 0.25), (0.20, 0.45))  # width, height of a plant on furniture

# Classes a rug may lie under (they stand on the floor on top of it), see the module docstring.
_RUG_OK = frozenset({"double_bed", "single_bed", "kids_bed", "nightstand", "chair", "armchair",
                     "sofa", "coffee_table", "table", "stool", "dressing_chair", "plant"})
_HANGING = vocab.HANGING_CLASSES
_ZONE = "__zone__"


@dataclass(frozen=True)
class GeneratorSettings:
    """Knobs of the procedural bedroom generator (all lengths in metres).

    Members:
        room_side_m: range of the room's side lengths (each side drawn in it; per-programme
            sub-ranges keep kids rooms smaller and master bedrooms larger).
        room_height_m: range of the ceiling height.
        min_objects, max_objects: object count bounds per room (a room with fewer is
            re-furnished, optional furniture stops at the maximum).
        programme_weights: relative frequency of the room programmes ``master`` (double bed),
            ``single`` (one or two single beds), ``kids`` and ``guest`` (sofa, no bed).
        furnishing: range of the per-room factor that scales the probability of every optional
            piece of furniture (sparse to full rooms).
        target_objects: mean and standard deviation of a per-room object budget (rounded,
            clipped to ``min_objects .. max_objects``): optional furniture stops at the budget,
            which shapes the count distribution (rooms too small for their budget end lower).
        clearance_m: least gap between objects not meant to touch, horizontally (must exceed
            the relations' 2 cm touch margin) and, plus 2 cm, vertically (so it exceeds the
            5 cm "on" tolerance: a lamp above a wardrobe is never read as on it).
        touch_gap_m: range of the gap between objects placed flush (night stand beside bed,
            chair pushed to a desk); must stay below the relations' touch margin.
        wall_gap_m: range of the gap between a wall and furniture standing against it.
        off_axis_probability: chance that a free-standing object (chair, stool, armchair, plant,
            table) is turned off the wall directions.
        round_decimals: boxes are rounded to this many decimals (0.1 mm), so a layout written
            to JSON reads back identical.
        variety: chance scale (0 .. 1) of arrangements the default rules never make but users
            ask for: a rug under the whole bed (the bed on it) or apart at its foot, a rug
            before a sofa instead of under it, a floor plant flush beside a piece of furniture,
            a table lamp on an armchair's side table.
            0 (the default, and the benchmark splits) draws nothing extra, so the rooms are
            exactly those of ``variety``-less settings; training may add rooms drawn with it.
    """

    room_side_m: tuple[float, float] = (2.4, 7.0)
    room_height_m: tuple[float, float] = (2.5, 3.2)
    min_objects: int = 4
    max_objects: int = 18
    programme_weights: tuple[tuple[str, float], ...] = (
        ("master", 0.66), ("single", 0.18), ("kids", 0.14), ("guest", 0.02))
    furnishing: tuple[float, float] = (1.0, 2.1)
    target_objects: tuple[float, float] = (16.5, 2.0)
    clearance_m: float = 0.05
    touch_gap_m: tuple[float, float] = (0.001, 0.01)
    wall_gap_m: tuple[float, float] = (0.001, 0.02)
    off_axis_probability: float = 0.12
    round_decimals: int = 4
    variety: float = 0.0

    def __post_init__(self):
        def bad(name, value, fix):
            raise InputError(f"generator settings: {name} = {value!r} is invalid; {fix}")

        for name in ("room_side_m", "room_height_m", "furnishing", "touch_gap_m", "wall_gap_m"):
            v = getattr(self, name)
            if (not isinstance(v, (tuple, list)) or len(v) != 2
                    or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in v)
                    or not 0 <= v[0] <= v[1]):
                bad(name, v, "give (low, high) with 0 <= low <= high")
        t = self.target_objects
        if (not isinstance(t, (tuple, list)) or len(t) != 2
                or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in t)
                or t[1] < 0):
            bad("target_objects", t, "give (mean, standard deviation >= 0)")
        if self.room_side_m[0] < 2.4 or self.room_side_m[1] > 12:
            bad("room_side_m", self.room_side_m, "keep sides within 2.4 .. 12 m (a bed must fit)")
        if self.room_height_m[0] < 2.2:
            bad("room_height_m", self.room_height_m,
                "ceilings below 2.2 m leave no room for wardrobes")
        if not (isinstance(self.min_objects, int) and isinstance(self.max_objects, int)
                and 1 <= self.min_objects <= self.max_objects):
            bad("min_objects/max_objects", (self.min_objects, self.max_objects),
                "need integers 1 <= min_objects <= max_objects")
        if self.max_objects < 4:
            bad("max_objects", self.max_objects, "use at least 4 (bed, two stands, a lamp)")
        known = {"master", "single", "kids", "guest"}
        w = dict(self.programme_weights)
        if not w or set(w) - known or any(x < 0 for x in w.values()) or sum(w.values()) <= 0:
            bad("programme_weights", self.programme_weights,
                f"give (name, weight >= 0) pairs with names from {sorted(known)} and a "
                "positive sum")
        if not 0.02 < self.clearance_m < 1:
            bad("clearance_m", self.clearance_m, "use a gap above the 2 cm touch margin, below 1 m")
        if self.touch_gap_m[1] >= 0.02:
            bad("touch_gap_m", self.touch_gap_m, "flush gaps must stay below the 2 cm touch margin")
        if not 0 <= self.off_axis_probability <= 1:
            bad("off_axis_probability", self.off_axis_probability, "use a probability in [0, 1]")
        if not (isinstance(self.variety, (int, float)) and 0 <= self.variety <= 1):
            bad("variety", self.variety, "use a chance scale in [0, 1]")
        if not isinstance(self.round_decimals, int) or not 3 <= self.round_decimals <= 9:
            bad("round_decimals", self.round_decimals, "use an integer 3 .. 9")

    def to_json(self) -> dict:
        out = {f.name: _plain(getattr(self, f.name)) for f in fields(self)}
        if not self.variety:
            # Rooms without variety are the ones made before the knob existed: leaving the
            # key out keeps the caches written then valid.
            del out["variety"]
        return out


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


DEFAULT_SETTINGS = GeneratorSettings()


# ------------------------------------------------------------------------------- seeding
def room_seed(split_seed: int, index: int) -> int:
    """The seed of room ``index`` of a split: a well-mixed 63-bit integer of both numbers."""
    state = np.random.SeedSequence([int(split_seed), int(index)]).generate_state(2, np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])


def _python_rng(seed: int | np.random.Generator) -> random.Random:
    if isinstance(seed, np.random.Generator):
        return random.Random(int(seed.integers(0, 2**63 - 1)))
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return random.Random(int(seed))
    raise InputError(f"generate_room: seed must be an int or a numpy Generator, got {seed!r}")
