"""What goes into a bedroom: doors, beds with nightstands and rugs, wardrobes, desk, dressing
table, TV, storage, seating, plants and lights, each placed by the builder's verbs."""
from __future__ import annotations

import math

from .builder import _Piece, _rot_rect
from .settings import _HANGING, _NB, _SMALL_PLANT


# Rugs the extra arrangements lay stay inside the sizes the default rules make (width along the
# wall the bed or sofa backs onto, depth into the room), so the class's size range does not move.
_RUG_WIDTH = (1.2, 3.2)
_RUG_DEPTH = (1.2, 2.4)


class _Furniture:
    """The furnishing verbs of a room: its doors, beds and stands, furniture groups, lights
    (a mixin of :class:`.room._Room`; every method works on ``self``, a :class:`.builder._RoomBase`)."""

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

    def bed_rug(self, bed_info):
        """The bed's rug: under its lower part (the rule) or, with variety, under the whole
        bed (which then reads as standing on it) or apart at its foot."""
        if self.varied(0.7):
            placed = (self.rug_under_whole_bed(bed_info) if self.chance(0.5)
                      else self.rug_at_foot(bed_info))
            if placed is not None:
                return placed
        return self.rug_under_bed(bed_info)

    def wall_rug(self, k, u_a, u_b, v_a, v_b):
        """A rug covering ``u_a .. u_b`` x ``v_a .. v_b`` in wall ``k``'s frame, turned like the
        wall's furniture (its width along the wall, as the bed's rug); None when its size
        leaves the rug range of the default rooms or it does not fit."""
        w, d = u_b - u_a, v_b - v_a
        if not (_RUG_WIDTH[0] <= w <= _RUG_WIDTH[1] and _RUG_DEPTH[0] <= d <= _RUG_DEPTH[1]):
            return None
        cx, cy = self.to_world(k, (u_a + u_b) / 2, (v_a + v_b) / 2)
        return self.add("rug", cx, cy, 0.0, w, d, self.r.uniform(0.01, 0.02), self.walls[k][0])

    def rug_under_whole_bed(self, bed_info):
        piece, k, u0, u1, _ = bed_info
        r = self.r
        length, depth = self.walls[k][4], self.walls[(k + 1) % 4][4]
        v_foot = self.to_wall(k, piece.cx, piece.cy)[1] + piece.d / 2
        for t in range(4):
            shrink = 1.0 - 0.2 * t
            side = r.uniform(0.2, 0.6) * shrink
            foot = r.uniform(0.2, 0.6) * shrink
            a0, a1 = max(u0 - side, 0.0), min(u1 + side, length)
            rug = self.wall_rug(k, a0, a1, 0.0, min(v_foot + foot, depth - 0.6))
            if rug is not None:
                return rug
        return None

    def rug_at_foot(self, bed_info):
        piece, k, _, _, _ = bed_info
        r = self.r
        length, depth = self.walls[k][4], self.walls[(k + 1) % 4][4]
        u_mid, v_mid = self.to_wall(k, piece.cx, piece.cy)
        v_foot = v_mid + piece.d / 2
        for _ in range(4):
            along = min(r.uniform(1.3, 2.4), length - 0.1)
            u_c = min(max(u_mid + r.uniform(-0.15, 0.15), along / 2 + 0.05),
                      length - along / 2 - 0.05)
            v0 = v_foot + r.uniform(self.g, 0.35)
            v1 = min(v0 + r.uniform(1.2, 1.8), depth - 0.6)
            rug = self.wall_rug(k, u_c - along / 2, u_c + along / 2, v0, v1)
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
                table = self.add("table", tx, ty, 0.0, tw, td, th, self.walls[k][0],
                                 top=self.s.variety > 0)
                if table is not None and self.varied(0.5):  # a reading lamp beside the chair
                    self.put_on(table, "table_lamp")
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
            # variety: the rug starts clear in front of the sofa instead of under its front
            start = (v_front + self.r.uniform(self.g, 0.15) if self.varied(0.5)
                     else v_front - 0.25)
            rw = sofa.w + self.r.uniform(0.0, 0.6)
            rd = v_table_far + self.r.uniform(0.3, 0.6) - start
            if start > v_front:  # as deep as a rug that starts under the sofa
                rd = max(rd, _RUG_DEPTH[0] + 0.1)
            for _ in range(3):
                u = sofa.u0 + sofa.w / 2
                cx, cy = self.to_world(k, u, start + rd / 2)
                if self.add("rug", cx, cy, 0.0, rw, rd, self.r.uniform(0.01, 0.02),
                            self.walls[k][0]) is not None:
                    break
                rw, rd = rw * 0.85, rd * 0.85
                if start > v_front:
                    rd = max(rd, _RUG_DEPTH[0] + 0.1)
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
            if self.varied(0.6) and self.plant_beside(w, h) is not None:
                continue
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

    def plant_beside(self, w, h):
        """Variety: a floor plant flush against a side of a piece standing on the floor."""
        r = self.r
        hosts = [p for p in self.pieces
                 if p.z0 == 0.0 and p.cls not in ("rug", "plant") and p.cls not in _HANGING]
        for _ in range(12 if hosts else 0):
            host = r.choice(hosts)
            x0, y0, x1, y1 = host.rect
            off = self.touch_gap() + w / 2
            side = r.randrange(4)
            if side < 2:
                cx = x0 - off if side == 0 else x1 + off
                cy = r.uniform(min(y0 + w / 2, y1 - w / 2), max(y0 + w / 2, y1 - w / 2))
            else:
                cy = y0 - off if side == 2 else y1 + off
                cx = r.uniform(min(x0 + w / 2, x1 - w / 2), max(x0 + w / 2, x1 - w / 2))
            # the host is left out of the check: the plant's footprint is outside the host's
            plant = self.add("plant", cx, cy, 0.0, w, w, h, (host.bin + 3) // 6 * 6 % _NB,
                             ignore=(host.oid,))
            if plant is not None:
                return plant
        return None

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
