"""Procedural bedrooms: an open, regenerable stand-in for the SUNCG bedrooms of the paper.

A room is furnished the way an interior designer would do it, by rules, not by sampling a
learned model:

* **Room.** Sides ``2.8 .. 6`` m, height ``2.5 .. 3.2`` m; one or two doors, each with a swing
  zone that stays free (a rug may lie in it).
* **Room programme.** A master bedroom (double bed), a single or twin room (single beds), a
  kids room (kids beds, children's cabinets, a desk, a play rug) or, rarely, a guest room with a
  sofa instead of a bed. Optional furniture is drawn with per-programme probabilities scaled by
  a per-room furnishing level, so sparse and full rooms both occur (4 .. 18 objects, mean ~13 as
  the paper's SUNCG bedrooms, 13.15).
* **Bed.** Headboard against a wall (not the door's when avoidable), centred on the wall or, for
  single and kids beds, pushed into a corner. The walkway beside the bed and the strip at its
  foot stay free of furniture.
* **Night stands** stand flush beside the bed (gap ``touch_gap_m``, below the relations' 2 cm
  touch margin, so the pair reads as touching), backs to the same wall; a **table lamp** (or a
  small plant) stands on a stand: its bottom is exactly the stand's top and its footprint lies
  strictly inside the stand's, ``clearance_m`` from every edge.
* **Wall furniture** (wardrobes, cabinets, children's cabinets, bookshelves, shelves, dressing
  tables, desks, TV stands, sofas) has its back to a wall and faces into the room, preferring
  corners; a wardrobe keeps a free strip in front of its doors. A second wardrobe may continue a
  first one flush (touching).
* **Groups.** A desk gets a chair in front facing it (pushed in flush, or a little back); a
  dressing table a stool or a dressing chair; a TV stand stands on the wall the bed faces, on
  the bed's axis, with a television on it; a sofa a coffee table in front; an armchair sits in a
  corner, sometimes turned 45 degrees, with a side table; a kids room may get a small table with
  chairs facing it.
* **Rug.** Under the lower part of the bed, reaching past its foot and sides: it lies on the
  floor (``z = 0``, 1-2 cm thick) and the bed and night stands stand on the floor too, never on
  the rug (the rug starts beyond the head end, so no stand is inside it). A rug may pass under
  beds, stands, chairs, tables and plants, never under wall furniture.
* **Lamps.** Ceiling lamps at the ceiling near the room's centre; pendant lamps hang from the
  ceiling over the bed, the room's centre, a desk, or (instead of table lamps) over the night
  stands. A hanging lamp's footprint is either strictly inside or clear of every other object's
  footprint, so the relations read it cleanly (``inside`` / directional, never a grazing
  ``touching``).
* **Plants** stand in free corners or along walls; small ones sometimes on cabinets, desks,
  shelves or night stands.
* **Orientation.** Everything follows the walls (angle bins 0, 6, 12, 18); about
  ``off_axis_probability`` of the free-standing objects (chairs, stools, armchairs, plants,
  tables) are turned by one or two bins, and corner armchairs by 45 degrees.
* **Geometry.** Every object lies inside the room and stands on the floor (``z = 0``) unless it
  is supported (``on``) or hangs from the ceiling (top at the ceiling). Objects not meant to
  touch keep at least ``clearance_m`` (5 cm) apart, in 3D, so nothing interpenetrates except a
  supported object and its support (they share a plane) and the rug. Footprints are the
  axis-aligned bounds of the rotated footprint, as in :mod:`pipeline.relations`.

Wall frames. Wall ``k`` has a frame ``(u, v)``: ``u`` runs along the wall, ``v`` is the distance
into the room. An object with its back to wall ``k`` faces ``+v``: canonical front is ``-Y`` and
the front after a yaw ``psi`` is ``(sin psi, -cos psi)``, so the wall ``y = Y`` gives bin 0,
``x = 0`` bin 6 (front ``+X``), ``y = 0`` bin 12 (front ``+Y``) and ``x = X`` bin 18 (front
``-X``).

Determinism: :func:`generate_room` draws everything from one ``random.Random`` seeded from its
argument; room ``i`` of a split uses :func:`room_seed` ``(split_seed, i)``, so a room does not
depend on how many rooms are generated or by how many worker processes.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field, fields
from typing import Iterable

import numpy as np

from ..graph import vocab
from ..errors import InputError
from .layout import Layout, LayoutObject

# Bump when the rules change: cached datasets made by another version are regenerated.
GENERATOR_VERSION = "bedroom-1"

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
_HANGING = frozenset({"ceiling_lamp", "pendant_lamp"})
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
    """

    room_side_m: tuple[float, float] = (2.8, 6.0)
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
        if self.room_side_m[0] < 2.5 or self.room_side_m[1] > 12:
            bad("room_side_m", self.room_side_m, "keep sides within 2.5 .. 12 m (a bed must fit)")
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
        if not isinstance(self.round_decimals, int) or not 3 <= self.round_decimals <= 9:
            bad("round_decimals", self.round_decimals, "use an integer 3 .. 9")

    def to_json(self) -> dict:
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}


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


# ------------------------------------------------------------------------------- builder
@dataclass
class _Piece:
    cls: str
    cx: float
    cy: float
    z0: float
    w: float  # canonical width (local x)
    d: float  # canonical depth (local y)
    h: float
    bin: int
    rect: tuple[float, float, float, float]  # rotated footprint bounds x0, y0, x1, y1
    oid: int
    top_surface: bool = False  # may carry a lamp / plant / TV
    wall: int = -1  # wall index when standing against a wall
    u0: float = 0.0  # start along that wall
    carries: list = field(default_factory=list)


def _rot_rect(cx, cy, w, d, k):
    c, s = abs(_COS[k]), abs(_SIN[k])
    hx = (c * w + s * d) / 2
    hy = (s * w + c * d) / 2
    return (cx - hx, cy - hy, cx + hx, cy + hy)


class _Room:
    """One room being furnished. Obstacles are tuples
    ``(x0, y0, x1, y1, z0, z1, cls, oid, allow)``; zones have cls ``__zone__`` and the set of
    classes allowed in them."""

    def __init__(self, r: random.Random, s: GeneratorSettings, programme: str):
        self.r, self.s, self.programme = r, s, programme
        lo, hi = s.room_side_m
        sub = {"master": (3.2, 6.0), "single": (2.8, 5.2), "kids": (2.8, 5.2), "guest": (2.8, 5.2)}
        a, b = sub[programme]
        a, b = max(a, lo), min(b, hi)
        if a > b:
            a, b = lo, hi
        self.X = round(r.uniform(a, b), 2)
        self.Y = round(r.uniform(a, b), 2)
        self.Z = round(r.uniform(*s.room_height_m), 2)
        self.g = s.clearance_m
        self.gz = s.clearance_m + 0.02
        self.pieces: list[_Piece] = []
        self.obstacles: list[tuple] = []
        self.level = r.uniform(*s.furnishing)
        mu, sd = s.target_objects
        self.budget = min(s.max_objects, max(s.min_objects, round(r.gauss(mu, sd))))
        self.reserved = 0  # slots kept for lamps decided early
        X, Y = self.X, self.Y
        # (bin, origin, e_u, e_v, length) per wall: back y=Y, left x=0, front y=0, right x=X.
        self.walls = (
            (0, (0.0, Y), (1.0, 0.0), (0.0, -1.0), X),
            (6, (0.0, 0.0), (0.0, 1.0), (1.0, 0.0), Y),
            (12, (X, 0.0), (-1.0, 0.0), (0.0, 1.0), X),
            (18, (X, Y), (0.0, -1.0), (-1.0, 0.0), Y),
        )
        self.door_walls: set[int] = set()

    # ------------------------------------------------------------------ small helpers
    def p(self, prob: float) -> bool:
        """An optional item: its probability scaled by the room's furnishing level."""
        return self.r.random() < min(0.97, prob * self.level)

    def chance(self, prob: float) -> bool:
        return self.r.random() < prob

    def room_left(self, k: int = 1) -> bool:
        return len(self.pieces) + k + self.reserved <= self.budget

    def wall_gap(self) -> float:
        return self.r.uniform(*self.s.wall_gap_m)

    def touch_gap(self) -> float:
        return self.r.uniform(*self.s.touch_gap_m)

    def size(self, cls: str, variant: int | None = None) -> tuple[float, float, float]:
        r = self.r
        variants = _SIZES[cls]
        if variant is None:
            x = r.random() * sum(v[0] for v in variants)
            for variant, v in enumerate(variants):
                x -= v[0]
                if x <= 0:
                    break
        _, wr, dr, hr = variants[variant]
        w = r.uniform(*wr)
        d = w if dr is None else r.uniform(*dr)
        if cls == "television":  # 16:9 screen plus a foot
            h = 0.5625 * w + r.uniform(0.0, 0.12)
        else:
            h = r.uniform(*hr)
        return w, d, h

    def to_world(self, k: int, u: float, v: float) -> tuple[float, float]:
        _, o, eu, ev, _ = self.walls[k]
        return o[0] + u * eu[0] + v * ev[0], o[1] + u * eu[1] + v * ev[1]

    def to_wall(self, k: int, x: float, y: float) -> tuple[float, float]:
        _, o, eu, ev, _ = self.walls[k]
        dx, dy = x - o[0], y - o[1]
        return dx * eu[0] + dy * eu[1], dx * ev[0] + dy * ev[1]

    def wall_rect(self, k, u0, u1, v0, v1):
        x0, y0 = self.to_world(k, u0, v0)
        x1, y1 = self.to_world(k, u1, v1)
        return (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))

    def off_axis(self, k: int, steps=(1, 1, 2)) -> int:
        """The bin ``k``, or with ``off_axis_probability`` turned by a few bins."""
        if self.r.random() < self.s.off_axis_probability:
            return (k + self.r.choice((-1, 1)) * self.r.choice(steps)) % _NB
        return k

    # ------------------------------------------------------------------ collision rules
    def fits(self, rect, z0, z1, cls, ignore=(), supported=False) -> bool:
        x0, y0, x1, y1 = rect
        e = 1e-9
        if x0 < -e or y0 < -e or x1 > self.X + e or y1 > self.Y + e or z1 > self.Z + e or z0 < -e:
            return False
        g, gz = self.g, self.gz
        hanging = cls in _HANGING
        floor = not hanging and not supported
        for (a0, b0, a1, b1, c0, c1, ocls, oid, allow) in self.obstacles:
            if oid in ignore:
                continue
            if ocls is _ZONE:
                if floor and cls not in allow and x0 < a1 and a0 < x1 and y0 < b1 and b0 < y1 \
                        and z0 < c1:
                    return False
                continue
            if floor and ((ocls == "rug" and cls in _RUG_OK) or (cls == "rug" and ocls in _RUG_OK)):
                continue
            sx = a0 - x1 if a0 - x1 > x0 - a1 else x0 - a1
            sy = b0 - y1 if b0 - y1 > y0 - b1 else y0 - b1
            if sx < g and sy < g:
                sz = c0 - z1 if c0 - z1 > z0 - c1 else z0 - c1
                if sz < gz:
                    return False
                if (hanging and ocls not in _HANGING and c1 > 1.5) or (
                        ocls in _HANGING and not hanging and z1 > 1.5):
                    return False  # no lamp hangs over a wardrobe or bookshelf
                if hanging or ocls in _HANGING:
                    # Vertically clear: the footprints must still be nested with a margin,
                    # so that the relations read "inside"/"surrounding", not a graze.
                    m = 0.03
                    inner = x0 - a0 >= m and a1 - x1 >= m and y0 - b0 >= m and b1 - y1 >= m
                    outer = a0 - x0 >= m and x1 - a1 >= m and b0 - y0 >= m and y1 - b1 >= m
                    if not (inner or outer):
                        return False
        return True

    def add(self, cls, cx, cy, z0, w, d, h, k, *, top=False, ignore=(), supported=False,
            check=True) -> _Piece | None:
        rect = _rot_rect(cx, cy, w, d, k)
        if check and not self.fits(rect, z0, z0 + h, cls, ignore, supported):
            return None
        piece = _Piece(cls, cx, cy, z0, w, d, h, k, rect, len(self.obstacles), top)
        self.pieces.append(piece)
        self.obstacles.append((*rect, z0, z0 + h, cls, piece.oid, None))
        return piece

    def zone(self, rect, allow=frozenset({"rug"})) -> None:
        x0, y0, x1, y1 = rect
        x0, y0 = max(0.0, x0), max(0.0, y0)
        x1, y1 = min(self.X, x1), min(self.Y, y1)
        if x1 > x0 and y1 > y0:
            self.obstacles.append((x0, y0, x1, y1, 0.0, 0.5, _ZONE, len(self.obstacles), allow))

    # ------------------------------------------------------------------ placement verbs
    def against_wall(self, k, u0, cls, w, d, h, *, gap=None, bin_offset=0, top=False,
                     ignore=()) -> _Piece | None:
        """Place with the back to wall ``k``, spanning ``u0 .. u0 + w`` along it."""
        v = (self.wall_gap() if gap is None else gap) + d / 2
        cx, cy = self.to_world(k, u0 + w / 2, v)
        piece = self.add(cls, cx, cy, 0.0, w, d, h, (self.walls[k][0] + bin_offset) % _NB,
                         top=top, ignore=ignore)
        if piece is not None:
            piece.wall, piece.u0 = k, u0
        return piece

    def wall_slots(self, k, cls, w, depth, h):
        """Free stretches ``(a, b)`` along wall ``k`` (``b - a >= w``) for an object of
        footprint ``w`` along the wall and ``depth`` into the room (wall gap included)."""
        length = self.walls[k][4]
        g, gz = self.g, self.gz
        blocked = []
        for (a0, b0, a1, b1, c0, c1, ocls, oid, allow) in self.obstacles:
            if ocls is _ZONE:
                if cls in allow:
                    continue
                m = 0.0
            elif (ocls == "rug" and cls in _RUG_OK) or (cls == "rug" and ocls in _RUG_OK):
                continue
            else:
                if c0 - h >= gz:  # far above (a hanging lamp): no conflict on the floor
                    continue
                m = g
            u_a, v_a = self.to_wall(k, a0, b0)
            u_b, v_b = self.to_wall(k, a1, b1)
            v0, v1 = min(v_a, v_b), max(v_a, v_b)
            if v0 < depth + m and v1 > -m:
                blocked.append((min(u_a, u_b) - m, max(u_a, u_b) + m))
        blocked.sort()
        slots, cursor = [], 0.0
        for lo, hi in blocked:
            if lo - cursor >= w:
                slots.append((cursor, lo))
            cursor = max(cursor, hi)
        if length - cursor >= w:
            slots.append((cursor, length))
        return slots

    def on_wall_anywhere(self, cls, dims=None, *, walls=None, corner=0.5, top=False
                         ) -> _Piece | None:
        """Back to a free stretch of some wall (a corner with probability ``corner``)."""
        r = self.r
        w, d, h = dims or self.size(cls)
        h = min(h, self.Z - 0.08)
        order = list(walls if walls is not None else range(4))
        r.shuffle(order)
        min_w = _SIZES[cls][0][1][0]
        for attempt in range(2):
            for k in order:
                length = self.walls[k][4]
                gap = self.wall_gap()
                slots = self.wall_slots(k, cls, w, gap + d, h)
                if not slots:
                    continue
                ends = [sl for sl in slots if sl[0] <= 1e-9 or sl[1] >= length - 1e-9]
                if ends and r.random() < corner:
                    a, b = r.choice(ends)
                    if a <= 1e-9:
                        u0 = min(a + self.wall_gap(), b - w)
                    else:
                        u0 = max(b - w - self.wall_gap(), a)
                else:
                    a, b = r.choices(slots, [sl[1] - sl[0] - w + 1e-3 for sl in slots])[0]
                    u0 = r.uniform(a, b - w)
                piece = self.against_wall(k, u0, cls, w, d, h, gap=gap, top=top)
                if piece is not None:
                    return piece
            if w <= min_w:
                break
            w = max(min_w, w * 0.8)  # a narrower model of the same class
        return None

    def put_on(self, support: _Piece, cls, dims=None, *, at_back=False) -> _Piece | None:
        """Stand ``cls`` on ``support``: bottom at its top, footprint strictly inside."""
        if not support.top_surface or not self.room_left():
            return None
        r = self.r
        w, d, h = dims or self.size(cls)
        m = self.g  # margin from every edge of the support
        # The support may be turned by 90 degrees: work in its own frame.
        w = min(w, support.w - 2 * m - 0.01)
        d = min(d, support.d - 2 * m - 0.01)
        if cls in ("table_lamp", "plant"):
            d = w = min(w, d)
        if w < 0.06 or d < 0.04:
            return None
        h = min(h, self.Z - support.z0 - support.h - 0.3)
        if h < 0.1:
            return None
        for _ in range(4):
            lx = r.uniform(-(support.w / 2 - m - w / 2), support.w / 2 - m - w / 2)
            ly_max = support.d / 2 - m - d / 2
            ly = r.uniform(0.3 * ly_max, ly_max) if at_back else r.uniform(-ly_max, ly_max)
            k = support.bin
            # local +y is "back" (canonical front faces -Y)
            cx = support.cx + _COS[k] * lx - _SIN[k] * ly
            cy = support.cy + _SIN[k] * lx + _COS[k] * ly
            piece = self.add(cls, cx, cy, support.z0 + support.h, w, d, h, k,
                             ignore=(support.oid,), supported=True)
            if piece is not None:
                support.carries.append(piece)
                return piece
        return None

    def hang(self, cls, x, y, *, dims=None, bottom_min=1.9, jitter=0.5, tries=24):
        """A ceiling or pendant lamp with its top at the ceiling, near ``(x, y)``."""
        r = self.r
        w, d, h = dims or self.size(cls)
        h = min(h, self.Z - bottom_min)
        if h < 0.06:
            h = 0.06
        for t in range(tries):
            # widen the search as positions near the wanted spot are refused
            reach = jitter * (1 + 2 * t / max(1, tries))
            jx = 0.0 if t == 0 else r.uniform(-reach, reach)
            jy = 0.0 if t == 0 else r.uniform(-reach, reach)
            cx = min(max(x + jx, w / 2 + 0.05), self.X - w / 2 - 0.05)
            cy = min(max(y + jy, d / 2 + 0.05), self.Y - d / 2 - 0.05)
            piece = self.add(cls, cx, cy, self.Z - h, w, d, h, 0)
            if piece is not None:
                return piece
        return None

    def free_spot(self, cls, w, d, h, k, *, tries=20, margin=0.1, ignore=()):
        """Anywhere in the room away from the walls by ``margin``."""
        r = self.r
        for _ in range(tries):
            x0, y0, x1, y1 = _rot_rect(0, 0, w, d, k)
            lo_x, hi_x = margin - x0, self.X - margin - x1
            lo_y, hi_y = margin - y0, self.Y - margin - y1
            if lo_x > hi_x or lo_y > hi_y:
                return None
            piece = self.add(cls, r.uniform(lo_x, hi_x), r.uniform(lo_y, hi_y), 0.0, w, d, h, k,
                             ignore=ignore)
            if piece is not None:
                return piece
        return None

    # ------------------------------------------------------------------ the room shell
    def doors(self) -> None:
        r = self.r
        for n in range(2 if self.chance(0.25) else 1):
            k = r.randrange(4)
            length = self.walls[k][4]
            dw = r.uniform(0.8, 0.95) if n == 0 else r.uniform(0.7, 0.85)
            if r.random() < 0.7:  # near a corner, as most bedroom doors are
                u0 = r.uniform(0.05, 0.5)
                if r.random() < 0.5:
                    u0 = length - dw - u0
            else:
                u0 = r.uniform(0.05, length - dw - 0.05)
            self.zone(self.wall_rect(k, u0, u0 + dw, 0.0, dw + 0.05))
            self.door_walls.add(k)

    # ------------------------------------------------------------------ bed and stands
    def bed(self, cls, *, corner_probability=0.0, walls=None, u_hint=None):
        """Headboard against a wall; returns (piece, wall, u0, u1, against_wall_sides)."""
        r = self.r
        w, d, h = self.size(cls)
        h = min(h, self.Z - 0.6)
        order = list(walls if walls is not None else range(4))
        r.shuffle(order)
        # Prefer walls without a door (the bed faces the door rather than sitting beside it).
        order.sort(key=lambda k: k in self.door_walls)
        for k in order:
            length = self.walls[k][4]
            depth = self.walls[(k + 1) % 4][4]
            if length < w + 0.05 or depth < d + 0.6:
                continue
            if u_hint is not None:
                cands = [u_hint]
            elif r.random() < corner_probability:
                gap = self.wall_gap()
                cands = [gap, length - w - gap] if r.random() < 0.5 else [length - w - gap, gap]
            else:
                mid = (length - w) / 2
                cands = [mid + r.gauss(0, 0.05)] + [r.uniform(0.0, length - w) for _ in range(5)]
            for u0 in cands:
                u0 = min(max(u0, 0.0), length - w)
                piece = self.against_wall(k, u0, cls, w, d, h)
                if piece is None:
                    continue
                wall_sides = (u0 < 0.03, u0 + w > length - 0.03)
                self.bed_zones(k, u0, u0 + w, d, wall_sides)
                return piece, k, u0, u0 + w, wall_sides
        return None

    def bed_zones(self, k, u0, u1, d, wall_sides) -> None:
        """Walkways beside (beyond the stands' depth) and at the foot of a bed."""
        v_foot = d + 0.02
        if not wall_sides[0]:
            self.zone(self.wall_rect(k, u0 - 0.5, u0, 0.56, v_foot))
        if not wall_sides[1]:
            self.zone(self.wall_rect(k, u1, u1 + 0.5, 0.56, v_foot))
        self.zone(self.wall_rect(k, u0 - 0.2, u1 + 0.2, v_foot, v_foot + 0.5),
                  allow=frozenset({"rug", "stool"}))

    def nightstand(self, k, u_edge, side, dims=None, bed=None):
        """A stand flush beside a bed edge at ``u_edge`` (side -1: at lower u, +1: higher)."""
        if not self.room_left():
            return None
        w, d, h = dims or self.size("nightstand")
        gap = self.touch_gap()
        u0 = u_edge - gap - w if side < 0 else u_edge + gap
        length = self.walls[k][4]
        if u0 < 0 or u0 + w > length:
            return None
        return self.against_wall(k, u0, "nightstand", w, d, h, top=True,
                                 ignore=(bed.oid,) if bed is not None else ())

    def stands_for(self, bed_info, count):
        piece, k, u0, u1, wall_sides = bed_info
        dims = self.size("nightstand")
        stands = []
        sides = [s for s, against in ((-1, wall_sides[0]), (1, wall_sides[1])) if not against]
        self.r.shuffle(sides)
        for side in sides[:count]:
            if self.r.random() > 0.85:
                dims = self.size("nightstand")  # unmatched pair now and then
            st = self.nightstand(k, u0 if side < 0 else u1, side, dims, bed=piece)
            if st is not None:
                stands.append(st)
        return stands

    def dress_stands(self, stands, lamp_p=0.75, pendant_p=0.12):
        """Table lamps on the stands (a matched pair usually), or pendants above them."""
        if not stands:
            return
        if len(stands) == 2 and self.chance(pendant_p) and self.room_left(2):
            w = self.r.uniform(0.15, 0.3)
            bottom = self.r.uniform(1.1, 1.6)
            for st in stands:
                x0, y0, x1, y1 = st.rect
                ww = min(w, st.w - 0.1, st.d - 0.1)
                b = max(bottom, st.z0 + st.h + 0.45)
                # the lamp's box runs from its shade up to the ceiling (cord included)
                self.hang("pendant_lamp", (x0 + x1) / 2, (y0 + y1) / 2,
                          dims=(ww, ww, self.Z - b), bottom_min=b, jitter=0.0, tries=1)
            return
        pair = self.chance(0.8)
        dims = self.size("table_lamp")
        want = self.chance(lamp_p)
        for st in stands:
            if not (want if pair else self.chance(lamp_p)):
                if self.chance(0.12):
                    w, h = self.r.uniform(*_SMALL_PLANT[0]), self.r.uniform(*_SMALL_PLANT[1])
                    self.put_on(st, "plant", (w, w, h))
                continue
            self.put_on(st, "table_lamp", dims if pair else None, at_back=True)

    def rug_under_bed(self, bed_info):
        piece, k, u0, u1, wall_sides = bed_info
        r = self.r
        d = piece.d
        for t in range(6):
            shrink = 1.0 - 0.15 * t
            start = d * r.uniform(0.25, 0.5)
            foot = r.uniform(0.35, 0.8) * shrink
            side = r.uniform(0.25, 0.7) * shrink
            a0 = u0 - (0.0 if wall_sides[0] else side)
            a1 = u1 + (0.0 if wall_sides[1] else side)
            length = self.walls[k][4]
            depth = self.walls[(k + 1) % 4][4]
            a0, a1 = max(a0, 0.03), min(a1, length - 0.03)
            b0, b1 = start, min(d + foot, depth - 0.03)
            if a1 - a0 < 0.8 or b1 - b0 < 0.8:
                continue
            cx, cy = self.to_world(k, (a0 + a1) / 2, (b0 + b1) / 2)
            rug = self.add("rug", cx, cy, 0.0, a1 - a0, b1 - b0, r.uniform(0.01, 0.02),
                           self.walls[k][0])
            if rug is not None:
                return rug
        return None

    # ------------------------------------------------------------------ furniture groups
    def wardrobes(self, p_first, p_second):
        if not self.p(p_first) or not self.room_left():
            return
        first = self.on_wall_anywhere("wardrobe", corner=0.75)
        if first is None:
            return
        self.front_zone(first, 0.6)
        if not (self.p(p_second) and self.room_left()):
            return
        if self.chance(0.5):  # continue the run flush
            k, length = first.wall, self.walls[first.wall][4]
            w = self.size("wardrobe")[0]
            for u0 in (first.u0 + first.w + self.touch_gap(), first.u0 - self.touch_gap() - w):
                if u0 < 0 or u0 + w > length:
                    continue
                second = self.against_wall(k, u0, "wardrobe", w, first.d, first.h,
                                           ignore=(first.oid,))
                if second is not None:
                    self.front_zone(second, 0.6)
                    return
        second = self.on_wall_anywhere("wardrobe", corner=0.6)
        if second is not None:
            self.front_zone(second, 0.6)

    def front_zone(self, piece, depth, allow=frozenset({"rug"})):
        k, u0 = piece.wall, piece.u0
        v0 = self.to_wall(k, piece.cx, piece.cy)[1] + piece.d / 2
        self.zone(self.wall_rect(k, u0, u0 + piece.w, v0, v0 + depth), allow)

    def seat_in_front(self, table: _Piece, cls, *, touch_p=0.4, facing=True):
        """A chair/stool in front of a desk or dressing table, facing it."""
        if not self.room_left():
            return None
        r = self.r
        k = table.wall
        w, d, h = self.size(cls)
        v_front = self.to_wall(k, table.cx, table.cy)[1] + table.d / 2
        u_mid = table.u0 + table.w / 2 + r.uniform(-0.08, 0.08)
        wall_bin = self.walls[k][0]
        base = (wall_bin + 12) % _NB if facing else wall_bin
        turned = self.off_axis(base)
        if turned == base and r.random() < touch_p:
            gap = self.touch_gap()
        else:
            gap = r.uniform(self.g + 0.01, 0.3)
        x0, y0, x1, y1 = _rot_rect(0, 0, w, d, turned)
        # extent of the (possibly turned) seat along the wall normal
        ext_v = (y1 - y0) if k in (0, 2) else (x1 - x0)
        cx, cy = self.to_world(k, u_mid, v_front + gap + ext_v / 2)
        return self.add(cls, cx, cy, 0.0, w, d, h, turned, ignore=(table.oid,))

    def desk_group(self, chair_p=0.95, lamp_p=0.55):
        if not self.room_left(2):
            return None
        desk = self.on_wall_anywhere("desk", corner=0.4, top=True)
        if desk is None:
            return None
        if self.chance(chair_p):
            self.seat_in_front(desk, "chair")
        self.front_zone(desk, 0.75)  # where one sits: nothing else goes there
        if self.chance(lamp_p):
            self.put_on(desk, "table_lamp", at_back=True)
        elif self.chance(0.15):
            w, h = self.r.uniform(*_SMALL_PLANT[0]), self.r.uniform(*_SMALL_PLANT[1])
            self.put_on(desk, "plant", (w, w, h), at_back=True)
        return desk

    def dressing_group(self):
        if not self.room_left(2):
            return None
        variant = 0 if self.chance(0.6) else 1
        table = self.on_wall_anywhere("dressing_table", self.size("dressing_table", variant),
                                      corner=0.3, top=variant == 0)
        if table is None:
            return None
        x = self.r.random()
        if x < 0.55:
            self.seat_in_front(table, "stool", touch_p=0.35)
        elif x < 0.9:
            self.seat_in_front(table, "dressing_chair", touch_p=0.35)
        self.front_zone(table, 0.7)
        if variant == 0 and self.chance(0.3):
            self.put_on(table, "table_lamp", at_back=True)
        return table

    def tv_group(self, bed_info):
        """TV stand on the wall the bed faces, on the bed's axis, TV on it facing the bed."""
        if not self.room_left(2):
            return None
        bed, k = bed_info[0], bed_info[1]
        opp = (k + 2) % 4
        length = self.walls[opp][4]
        w, d, h = self.size("tv_stand")
        u_bed = self.to_wall(opp, bed.cx, bed.cy)[0]
        for t in range(4):
            ww = w * (1.0 - 0.12 * t)
            u0 = min(max(u_bed - ww / 2 + self.r.uniform(-0.12, 0.12), 0.0), length - ww)
            stand = self.against_wall(opp, u0, "tv_stand", ww, d, h, top=True)
            if stand is not None:
                if self.chance(0.95):
                    tw, td, th = self.size("television")
                    tw = min(tw, ww - 2 * self.g - 0.02)
                    th = 0.5625 * tw + self.r.uniform(0.0, 0.12)
                    self.put_on(stand, "television", (tw, td, th), at_back=True)
                return stand
        return None

    def tv_free(self):
        """A TV stand on any wall (rooms without a bed)."""
        stand = self.on_wall_anywhere("tv_stand", corner=0.2, top=True)
        if stand is not None and self.chance(0.95):
            tw, td, th = self.size("television")
            tw = min(tw, stand.w - 2 * self.g - 0.02)
            th = 0.5625 * tw + self.r.uniform(0.0, 0.12)
            self.put_on(stand, "television", (tw, td, th), at_back=True)
        return stand

    def storage(self, cls, *, corner=0.5, on_top=(("plant", 0.22), ("table_lamp", 0.15))):
        if not self.room_left():
            return None
        top = cls in ("cabinet", "children_cabinet", "shelf")
        piece = self.on_wall_anywhere(cls, corner=corner, top=top)
        if piece is None or not top:
            return piece
        if piece.z0 + piece.h < 1.3:
            for what, prob in on_top:
                if self.chance(prob):
                    if what == "plant":
                        w, h = self.r.uniform(*_SMALL_PLANT[0]), self.r.uniform(*_SMALL_PLANT[1])
                        self.put_on(piece, "plant", (w, w, h))
                    else:
                        self.put_on(piece, what)
                    break
        return piece

    def armchair_corner(self, table_p=0.4):
        """An armchair in a free corner, facing the room or turned 45 degrees into it."""
        if not self.room_left():
            return None
        r = self.r
        w, d, h = self.size("armchair")
        for _ in range(16):
            k = r.randrange(4)
            length = self.walls[k][4]
            at_start = r.random() < 0.5  # the u = 0 end of the wall
            in_corner = r.random() < 0.6
            gap = r.uniform(0.05, 0.2) if in_corner else r.uniform(0.3, max(0.3, length - 1.3))
            if in_corner and r.random() < 0.4:
                turned = (self.walls[k][0] + (3 if at_start else -3)) % _NB
            else:
                turned = self.off_axis(self.walls[k][0])
            x0, y0, x1, y1 = _rot_rect(0, 0, w, d, turned)
            eu = (x1 - x0) if k in (0, 2) else (y1 - y0)
            ev = (y1 - y0) if k in (0, 2) else (x1 - x0)
            u = gap + eu / 2 if at_start else length - gap - eu / 2
            cx, cy = self.to_world(k, u, self.wall_gap() + 0.04 + ev / 2)
            chair = self.add("armchair", cx, cy, 0.0, w, d, h, turned)
            if chair is None:
                continue
            if self.chance(table_p) and self.room_left():
                tw, td, th = self.size("table", 0)
                side = 1 if at_start else -1
                tu = u + side * (eu / 2 + r.uniform(self.g + 0.01, 0.15) + tw / 2)
                tx, ty = self.to_world(k, tu, self.wall_gap() + td / 2 + 0.05)
                self.add("table", tx, ty, 0.0, tw, td, th, self.walls[k][0])
            return chair
        return None

    def sofa_group(self, coffee_p=0.7, rug_p=0.4):
        if not self.room_left():
            return None
        sofa = self.on_wall_anywhere("sofa", corner=0.2)
        if sofa is None:
            return None
        k = sofa.wall
        v_front = self.to_wall(k, sofa.cx, sofa.cy)[1] + sofa.d / 2
        table = None
        if self.chance(coffee_p) and self.room_left():
            cw, cd, ch = self.size("coffee_table")
            cw = min(cw, sofa.w - 0.2)
            gap = self.r.uniform(0.3, 0.5)
            cx, cy = self.to_world(k, sofa.u0 + sofa.w / 2, v_front + gap + cd / 2)
            table = self.add("coffee_table", cx, cy, 0.0, cw, cd, ch,
                             self.off_axis(self.walls[k][0], steps=(1,)))
        if table is not None and self.chance(rug_p) and self.room_left():
            # from under the sofa's front to past the coffee table
            v_table_far = self.to_wall(k, table.cx, table.cy)[1] + table.d / 2
            rw = sofa.w + self.r.uniform(0.0, 0.6)
            rd = v_table_far + self.r.uniform(0.3, 0.6) - (v_front - 0.25)
            for _ in range(3):
                u = sofa.u0 + sofa.w / 2
                cx, cy = self.to_world(k, u, (v_front - 0.25) + rd / 2)
                if self.add("rug", cx, cy, 0.0, rw, rd, self.r.uniform(0.01, 0.02),
                            self.walls[k][0]) is not None:
                    break
                rw, rd = rw * 0.85, rd * 0.85
        return sofa

    def plants(self, mean):
        """Floor plants in corners and along walls; the count is roughly Poisson(mean)."""
        r = self.r
        count = 0
        x = r.random()
        p = math.exp(-mean)
        cum = p
        while x > cum and count < 4:
            count += 1
            p *= mean / count
            cum += p
        for _ in range(count):
            if not self.room_left():
                return
            w, d, h = self.size("plant")
            h = min(h, self.Z - 0.3)
            for _ in range(14):
                k = r.randrange(4)
                length = self.walls[k][4]
                if r.random() < 0.6:
                    u = r.uniform(0.02, 0.15) + w / 2
                    if r.random() < 0.5:
                        u = length - u
                else:
                    u = r.uniform(w / 2 + 0.02, length - w / 2 - 0.02)
                kb = self.walls[k][0]
                turned = kb if r.random() > self.s.off_axis_probability else r.randrange(_NB)
                x0, y0, x1, y1 = _rot_rect(0, 0, w, d, turned)
                ev = (y1 - y0) if k in (0, 2) else (x1 - x0)
                cx, cy = self.to_world(k, u, r.uniform(0.03, 0.15) + ev / 2)
                if self.add("plant", cx, cy, 0.0, w, d, h, turned) is not None:
                    break

    def kids_table(self):
        """A small table in the open with one or two chairs facing it."""
        if not self.room_left(2):
            return None
        r = self.r
        w, d, h = self.size("table", 1)
        w, h = min(w, 0.9), r.uniform(0.5, 0.62)
        table = self.free_spot("table", w, d, h, 0, margin=0.6)
        if table is None:
            return None
        n = 2 if r.random() < 0.5 else 1
        sides = [1, -1]
        r.shuffle(sides)
        for side in sides[:n]:
            if not self.room_left():
                break
            cw, cd, ch = self.size("chair")
            cw, cd, ch = cw * 0.8, cd * 0.8, ch * 0.75  # children's chairs
            gap = r.uniform(self.g + 0.01, 0.15)
            # side +1: chair behind the table (larger y), facing -Y (bin 0); -1: in front, bin 12
            cy = table.cy + side * (d / 2 + gap + cd / 2)
            self.add("chair", table.cx + r.uniform(-0.1, 0.1), cy, 0.0, cw, cd, ch,
                     self.off_axis(0 if side > 0 else 12))
        return table

    def lights(self, bed_info):
        """Ceiling light(s): near the centre, over the bed or over a desk."""
        r = self.r
        self.reserved = 0
        x = r.random()
        cx, cy = self.X / 2, self.Y / 2
        if x < 0.55:
            self.hang("ceiling_lamp", cx, cy, bottom_min=2.1)
        elif x < 0.9:
            if bed_info is not None and r.random() < 0.35:
                bed = bed_info[0]
                self.hang("pendant_lamp", bed.cx, bed.cy,
                          bottom_min=max(1.9, bed.z0 + bed.h + 0.8), jitter=0.3)
            else:
                self.hang("pendant_lamp", cx, cy, bottom_min=2.0)
        # an extra one: a second ceiling light in large rooms, or a pendant over a desk
        if self.X * self.Y > 14 and self.p(0.3) and self.room_left():
            self.hang("ceiling_lamp", cx + r.uniform(-1, 1), cy + r.uniform(-1, 1),
                      bottom_min=2.1, jitter=0.8)
        for piece in list(self.pieces):
            if piece.cls == "desk" and self.chance(0.08) and self.room_left():
                self.hang("pendant_lamp", piece.cx, piece.cy, bottom_min=1.6, jitter=0.0,
                          tries=1)

    # ------------------------------------------------------------------ programmes
    def furnish(self) -> None:
        self.doors()
        self.reserved = 1  # keep a slot for the ceiling light
        getattr(self, "_furnish_" + self.programme)()
        self.fill_up()

    def _furnish_master(self):
        bed = self.bed("double_bed", corner_probability=0.04)
        if bed is None:
            bed = self.bed("single_bed", corner_probability=0.5)
        self._bedroom_core(bed, stands=2 if self.chance(0.92) else 1, rug_p=0.38)
        self.wardrobes(0.9, 0.4)
        if bed is not None and self.p(0.5):
            self.tv_group(bed)
        if self.p(0.45):
            self.dressing_group()
        if self.p(0.38):
            self.desk_group()
        if self.p(0.55):
            self.storage("cabinet")
        if self.p(0.25):
            self.storage("bookshelf")
        if self.p(0.3):
            self.storage("shelf")
        if self.p(0.3):
            self.armchair_corner()
        if self.X * self.Y > 14 and self.p(0.1):
            self.sofa_group()
        if self.p(0.08):
            self.storage("chair", corner=0.3)
        if bed is not None and self.p(0.06) and self.room_left():
            self._bench(bed)
        self.plants(1.7 * self.level)
        self.lights(bed)

    def _furnish_single(self):
        twin = self.chance(0.2)
        if twin:
            bed = self._twin_beds("single_bed")
        else:
            bed = self.bed("single_bed", corner_probability=0.45)
            self._bedroom_core(bed, stands=2 if self.chance(0.7) else 1, rug_p=0.3)
        self.wardrobes(0.88, 0.25)
        if self.p(0.6):
            self.desk_group()
        if bed is not None and self.p(0.35):
            self.tv_group(bed)
        if self.p(0.25):
            self.dressing_group()
        if self.p(0.45):
            self.storage("cabinet")
        if self.p(0.3):
            self.storage("bookshelf")
        if self.p(0.3):
            self.storage("shelf")
        if self.p(0.2):
            self.armchair_corner()
        if self.p(0.1):
            self.storage("chair", corner=0.3)
        self.plants(1.4 * self.level)
        self.lights(bed)

    def _furnish_kids(self):
        r = self.r
        if self.chance(0.18):
            bed = self._twin_beds("kids_bed")
        else:
            bed = self.bed("kids_bed", corner_probability=0.6)
            self._bedroom_core(bed, stands=1 if self.chance(0.7) else 0, rug_p=0.15, lamp_p=0.6)
        if self.p(0.8):
            self.storage("children_cabinet", on_top=(("plant", 0.1), ("table_lamp", 0.15)))
            if self.p(0.45):
                self.storage("children_cabinet", on_top=(("plant", 0.1), ("table_lamp", 0.1)))
        if self.p(0.7):
            self.wardrobes(1.0, 0.1)
        if self.p(0.7):
            self.desk_group(lamp_p=0.45)
        if self.p(0.45):
            self.storage("bookshelf")
        if self.p(0.45):
            self.storage("shelf")
        if self.p(0.3) and self.room_left():  # play rug in the open
            w, d = r.uniform(1.2, 2.0), r.uniform(1.4, 2.4)
            for _ in range(4):
                if self.free_spot("rug", w, d, r.uniform(0.01, 0.02), 0, tries=6, margin=0.3):
                    break
                w, d = w * 0.85, d * 0.85
        if self.p(0.25):
            self.kids_table()
        if self.p(0.2):
            self.storage("cabinet")
        if self.p(0.1):
            self.armchair_corner(table_p=0.2)
        if self.p(0.2) and self.room_left():
            w, d, h = self.size("stool")
            self.free_spot("stool", w, d, h, self.off_axis(0), margin=0.3)
        if bed is not None and self.p(0.1):
            self.tv_group(bed)
        self.plants(0.9 * self.level)
        self.lights(bed)

    def _furnish_guest(self):
        self.sofa_group(coffee_p=0.85, rug_p=0.5)
        self.wardrobes(0.7, 0.1)
        if self.p(0.6):
            self.tv_free()
        if self.p(0.5):
            self.desk_group()
        if self.p(0.4):
            self.storage("cabinet")
        if self.p(0.3):
            self.storage("shelf")
        if self.p(0.3):
            self.storage("bookshelf")
        if self.p(0.35):
            self.armchair_corner()
        if self.p(0.3):
            self.dressing_group()
        self.plants(1.5 * self.level)
        self.lights(None)

    def _bedroom_core(self, bed, *, stands, rug_p, lamp_p=0.75):
        if bed is None:
            return
        st = self.stands_for(bed, stands)
        if self.p(rug_p) and self.room_left():
            self.rug_under_bed(bed)
        self.dress_stands(st, lamp_p=lamp_p)

    def _bench(self, bed_info):
        """A stool at the foot of the bed (in the foot walkway, which allows it)."""
        bed, k = bed_info[0], bed_info[1]
        w, d, h = self.size("stool")
        v = self.to_wall(k, bed.cx, bed.cy)[1] + bed.d / 2 + self.r.uniform(self.g + 0.01, 0.15)
        cx, cy = self.to_world(k, self.to_wall(k, bed.cx, bed.cy)[0], v + d / 2)
        self.add("stool", cx, cy, 0.0, w, d, h, self.off_axis(self.walls[k][0]))

    def _twin_beds(self, cls):
        """Two beds on one wall with a shared stand between them (or two corner beds)."""
        r = self.r
        w, d, h = self.size(cls)
        ns = self.size("nightstand")
        walls = list(range(4))
        r.shuffle(walls)
        walls.sort(key=lambda k: k in self.door_walls)
        for k in walls:
            length = self.walls[k][4]
            depth = self.walls[(k + 1) % 4][4]
            gap1, gap2 = self.touch_gap(), self.touch_gap()
            total = 2 * w + ns[0] + gap1 + gap2
            if length < total + 0.05 or depth < d + 0.6:
                continue
            u0 = (length - total) / 2 + r.uniform(-0.1, 0.1)
            u0 = min(max(u0, 0.0), length - total)
            b1 = self.against_wall(k, u0, cls, w, d, h)
            if b1 is None:
                continue
            stand = self.against_wall(k, u0 + w + gap1, "nightstand", *ns, top=True,
                                      ignore=(b1.oid,))
            if stand is None:
                self.pieces.pop()
                self.obstacles.pop()
                continue
            b2 = self.against_wall(k, u0 + w + gap1 + ns[0] + gap2, cls, w, d, h,
                                   ignore=(stand.oid,))
            if b2 is None:
                for _ in range(2):
                    self.pieces.pop()
                    self.obstacles.pop()
                continue
            info1 = (b1, k, u0, u0 + w, (u0 < 0.03, True))
            info2 = (b2, k, u0 + total - w, u0 + total, (True, u0 + total > length - 0.03))
            self.bed_zones(*info1[1:3], u0 + w, d, (info1[4][0], True))
            self.bed_zones(k, u0 + total - w, u0 + total, d, (True, info2[4][1]))
            self.dress_stands([stand], lamp_p=0.8)
            return info1
        # no wall holds both: fall back to one bed
        bed = self.bed(cls, corner_probability=0.5)
        self._bedroom_core(bed, stands=1, rug_p=0.2)
        return bed

    def fill_up(self) -> None:
        """Rooms below ``min_objects`` (tiny sparse rooms) get plants and storage."""
        tries = 0
        while len(self.pieces) < self.s.min_objects and tries < 30:
            tries += 1
            choice = tries % 3
            if choice == 0:
                self.plants(1.0)
            elif choice == 1:
                self.storage(self.r.choice(("cabinet", "shelf", "bookshelf")))
            else:
                if not any(p.cls in _HANGING for p in self.pieces):
                    self.hang("ceiling_lamp", self.X / 2, self.Y / 2, bottom_min=2.1)
                else:
                    self.plants(1.0)

    # ------------------------------------------------------------------ output
    def layout(self) -> Layout:
        nd = self.s.round_decimals
        objs = []
        for p in self.pieces:
            box = (p.cx - p.w / 2, p.cy - p.d / 2, p.z0, p.cx + p.w / 2, p.cy + p.d / 2, p.z0 + p.h)
            objs.append(LayoutObject(p.cls, tuple(round(v, nd) for v in box), p.bin))
        return Layout((self.X, self.Y, self.Z), tuple(objs))


def _draw_programme(r: random.Random, s: GeneratorSettings) -> str:
    names = [n for n, _ in s.programme_weights]
    weights = [w for _, w in s.programme_weights]
    return r.choices(names, weights)[0]


# ----------------------------------------------------------------------------- public API
def generate_room(seed: int | np.random.Generator, settings: GeneratorSettings | None = None
                  ) -> Layout:
    """One furnished bedroom (see the module docstring for the rules).

    Args:
        seed: an integer (same integer, same room) or a numpy Generator (one draw is taken).
        settings: generator knobs; :data:`DEFAULT_SETTINGS` when None.
    Returns:
        A validated :class:`~pipeline.layout.Layout` with ``min_objects .. max_objects``
        objects.
    """
    s = settings if settings is not None else DEFAULT_SETTINGS
    if not isinstance(s, GeneratorSettings):
        raise InputError("generate_room: settings must be a GeneratorSettings, got "
                         f"{type(s).__name__}")
    r = _python_rng(seed)
    for _ in range(50):
        room = _Room(r, s, _draw_programme(r, s))
        room.furnish()
        if s.min_objects <= len(room.pieces) <= s.max_objects:
            return room.layout()
    raise RuntimeError("generate_room: could not furnish a room within the object bounds; "
                       f"check the settings {s}")


def generate_split_rooms(split_seed: int, indices: Iterable[int],
                         settings: GeneratorSettings | None = None) -> list[Layout]:
    """Rooms ``indices`` of the split with seed ``split_seed`` (room i = room_seed(seed, i))."""
    return [generate_room(room_seed(split_seed, i), settings) for i in indices]


def _json_chunk(args) -> list[str]:
    """Worker: compact JSON lines of rooms ``start .. stop`` (picklable, module level)."""
    import json

    split_seed, start, stop, settings = args
    out = []
    for i in range(start, stop):
        out.append(json.dumps(layout_to_record(generate_room(room_seed(split_seed, i), settings)),
                              separators=(",", ":")))
    return out


def layout_to_record(layout: Layout) -> dict:
    """The layout's JSON without the per-line format key and ``none`` attributes (compact)."""
    objects = []
    for o in layout.objects:
        item = {"class": o.cls, "box": list(o.box), "angle_bin": o.angle_bin}
        if o.attribute != "none":
            item["attribute"] = o.attribute
        objects.append(item)
    return {"room": {"size": list(layout.room_size)}, "objects": objects}


def generate_json_lines(split_seed: int, start: int, stop: int, *,
                        settings: GeneratorSettings | None = None, workers: int = 2,
                        chunk: int = 500) -> list[str]:
    """Compact JSON lines of rooms ``start .. stop - 1``, in order, using ``workers`` processes.

    The result does not depend on ``workers`` or ``chunk``: each room has its own seed.
    """
    s = settings if settings is not None else DEFAULT_SETTINGS
    if stop <= start:
        return []
    jobs = [(split_seed, a, min(a + chunk, stop), s) for a in range(start, stop, chunk)]
    if workers <= 1 or stop - start <= 2 * chunk:
        return [line for job in jobs for line in _json_chunk(job)]
    import multiprocessing as mp

    # fork would copy the parent's threads' state (torch, BLAS); spawn is clean and the
    # workers import only this module's light dependencies.
    with mp.get_context("spawn").Pool(workers) as pool:
        return [line for part in pool.imap(_json_chunk, jobs) for line in part]


__all__ = ["DEFAULT_SETTINGS", "GENERATOR_VERSION", "GeneratorSettings", "generate_json_lines",
           "generate_room", "generate_split_rooms", "layout_to_record", "room_seed"]
