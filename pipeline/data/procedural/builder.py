"""The room being furnished: its walls, obstacles and zones, the collision rules and the
placement verbs (against a wall, on another object, hanging, a free spot), and its layout."""
from __future__ import annotations

import random
from dataclasses import dataclass, field

from ..layout import Layout, LayoutObject
from .settings import GeneratorSettings, _COS, _HANGING, _NB, _RUG_OK, _SIN, _SIZES, _ZONE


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


class _RoomBase:
    """One room being furnished. Obstacles are tuples
    ``(x0, y0, x1, y1, z0, z1, cls, oid, allow)``; zones have cls ``__zone__`` and the set of
    classes allowed in them."""

    def __init__(self, r: random.Random, s: GeneratorSettings, programme: str):
        self.r, self.s, self.programme = r, s, programme
        lo, hi = s.room_side_m
        sub = {"master": (2.9, 7.0), "single": (2.4, 6.0), "kids": (2.4, 6.0), "guest": (2.6, 6.0)}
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

    def varied(self, prob: float) -> bool:
        """An extra arrangement, ``prob`` scaled by the settings' ``variety``; with variety 0
        nothing is drawn, so the room is the one the default rules make."""
        return self.s.variety > 0 and self.r.random() < prob * self.s.variety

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

    # ------------------------------------------------------------------ output
    def layout(self) -> Layout:
        nd = self.s.round_decimals
        objs = []
        for p in self.pieces:
            box = (p.cx - p.w / 2, p.cy - p.d / 2, p.z0, p.cx + p.w / 2, p.cy + p.d / 2, p.z0 + p.h)
            objs.append(LayoutObject(p.cls, tuple(round(v, nd) for v in box), p.bin))
        return Layout((self.X, self.Y, self.Z), tuple(objs))
