"""The programmes that furnish a room (master, single, kids, guest bedroom) from the
furniture verbs, and the draw of a programme."""
from __future__ import annotations

import random

from .builder import _RoomBase
from .furniture import _Furniture
from .settings import GeneratorSettings, _HANGING


class _Room(_Furniture, _RoomBase):
    """One room being furnished: the programmes (master, single, kids, guest bedroom)."""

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
            self.bed_rug(bed)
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



def _draw_programme(r: random.Random, s: GeneratorSettings) -> str:
    names = [n for n, _ in s.programme_weights]
    weights = [w for _, w in s.programme_weights]
    return r.choices(names, weights)[0]
