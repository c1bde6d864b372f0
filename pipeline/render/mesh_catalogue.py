"""Procedural furniture meshes: the catalogue that builds ``scenes/meshes``.

Every object class of :mod:`pipeline.graph.vocab` has 2-3 procedurally built variants (a bed with
legs, frame, mattress, pillows and headboard; a chair with legs, seat and back; a lamp with
base, stem and shade; a wardrobe with plinth, doors and handles; ...), assembled from trimesh
primitives (boxes, cylinders, surfaces of revolution, icospheres). Parts are concatenated, not
boolean-merged: hidden inner faces cost nothing and, since the renderer's radiance (camera-space
depth and class code) is continuous across the intersection of two parts of the same object,
they add no discontinuities that the projective integrator would have to sample.

Generate the committed files with ``python -m pipeline.render.mesh_catalogue`` (writes
``scenes/meshes/*.ply`` and ``scenes/meshes/index.json``); :mod:`.meshes` loads them.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..graph import vocab
from .meshes import DEFAULT_MESH_DIR, MESH_INDEX_FORMAT, _load_library


# =============================================================================== primitives
# All builders work in metres in the canonical frame: x = width, y = depth (front at -y),
# z = height from the floor. They return lists of trimesh.Trimesh parts.
def _box(cx, cy, cz, sx, sy, sz):
    import trimesh

    m = trimesh.creation.box(extents=(sx, sy, sz))
    m.apply_translation((cx, cy, cz))
    return m


def _slab(x0, x1, y0, y1, z0, z1):
    """Axis-aligned box from its bounds."""
    return _box((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2, x1 - x0, y1 - y0, z1 - z0)


def _revolve(profile, cx=0.0, cy=0.0, sections=12):
    """Surface of revolution about the vertical axis through (cx, cy); ``profile`` is a list of
    (radius, z) from the bottom axis point outwards to the top axis point."""
    import trimesh

    m = trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=sections)
    if m.volume < 0:
        m.invert()
    m.apply_translation((cx, cy, 0.0))
    return m


def _cyl(cx, cy, z0, z1, r, sections=10):
    return _revolve([(0, z0), (r, z0), (r, z1), (0, z1)], cx, cy, sections)


def _frustum(cx, cy, z0, z1, r0, r1, sections=12):
    return _revolve([(0, z0), (r0, z0), (r1, z1), (0, z1)], cx, cy, sections)


def _ellipsoid(cx, cy, cz, rx, ry, rz):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=1)
    m.apply_scale((rx, ry, rz))
    m.apply_translation((cx, cy, cz))
    return m


def _legs(w, d, h, t=0.05, inset=0.03, round_=False):
    """Four vertical legs of thickness t from z = 0 to h at the corners of a w x d footprint."""
    parts = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            x = sx * (w / 2 - inset - t / 2)
            y = sy * (d / 2 - inset - t / 2)
            parts.append(_cyl(x, y, 0, h, t / 2, 8) if round_ else _box(x, y, h / 2, t, t, h))
    return parts


def _drawer_fronts(x0, x1, z0, z1, y_front, rows, cols=1, gap=0.015, depth=0.015, knob=True):
    """Drawer / door fronts on the front face ``y = y_front``, protruding by ``depth``."""
    parts = []
    cw = (x1 - x0 - gap * (cols + 1)) / cols
    rh = (z1 - z0 - gap * (rows + 1)) / rows
    for c in range(cols):
        for r in range(rows):
            xa = x0 + gap + c * (cw + gap)
            za = z0 + gap + r * (rh + gap)
            parts.append(_slab(xa, xa + cw, y_front - depth, y_front, za, za + rh))
            if knob:
                parts.append(_box(xa + cw / 2, y_front - depth - 0.01, za + rh * 0.6, 0.06, 0.02, 0.02))
    return parts


# =================================================================================== classes
def _bed(w, d, head_h, frame_h=0.32, mattress_h=0.22, leg_h=0.1, foot_h=None, pillows=2,
         rail=False):
    head_t = 0.07
    y_back = d / 2 - head_t
    parts = [_slab(-w / 2, w / 2, y_back, d / 2, 0, head_h)]  # headboard at the back
    for leg in _legs(w, d - head_t, leg_h, 0.06, 0.0):  # under the frame, not the headboard
        parts.append(leg.apply_translation((0, -head_t / 2, 0)))
    parts.append(_slab(-w / 2, w / 2, -d / 2, y_back, leg_h, frame_h))  # frame
    parts.append(_slab(-w / 2 + 0.03, w / 2 - 0.03, -d / 2 + 0.03, y_back - 0.01, frame_h,
                       frame_h + mattress_h))  # mattress
    top = frame_h + mattress_h
    pw = (w - 0.2 - 0.1 * (pillows - 1)) / pillows
    for i in range(pillows):
        x0 = -w / 2 + 0.1 + i * (pw + 0.1)
        parts.append(_slab(x0, x0 + pw, y_back - 0.45, y_back - 0.05, top, top + 0.12))
    parts.append(_slab(-w / 2 + 0.04, w / 2 - 0.04, -d / 2 + 0.04, y_back - 0.55, top,
                       top + 0.04))  # folded duvet
    if foot_h:
        parts.append(_slab(-w / 2, w / 2, -d / 2, -d / 2 + 0.05, 0, foot_h))
    if rail:  # a kid's bed guard rail along the +x side, upper half of the length
        parts.append(_slab(w / 2 - 0.04, w / 2, 0.0, y_back, frame_h, top + 0.2))
    return parts


def _chair(w, d, h, seat_h=0.46, back="panel", leg_t=0.04, round_legs=False):
    seat_t = 0.05
    parts = _legs(w, d, seat_h - seat_t, leg_t, 0.01, round_legs)
    parts.append(_slab(-w / 2, w / 2, -d / 2, d / 2, seat_h - seat_t, seat_h))
    yb0, yb1 = d / 2 - 0.05, d / 2 - 0.01
    if back == "panel":
        parts.append(_slab(-w / 2 + 0.01, w / 2 - 0.01, yb0, yb1, seat_h, h))
    else:  # two posts and three slats
        for sx in (-1, 1):
            parts.append(_slab(sx * (w / 2 - 0.01) - 0.02, sx * (w / 2 - 0.01) + 0.02, yb0, yb1,
                               seat_h, h))
        for k in range(3):
            z = seat_h + (h - seat_h) * (0.35 + 0.3 * k)
            parts.append(_slab(-w / 2 + 0.03, w / 2 - 0.03, yb0 + 0.01, yb1 - 0.01, z - 0.03, z + 0.03))
    return parts


def _armchair(w, d, h, seat_h=0.42, arm_h=0.62, arm_w=0.14, back_t=0.18, leg_h=0.08,
              cushions=1):
    parts = _legs(w, d, leg_h, 0.05, 0.04, True)
    parts.append(_slab(-w / 2, w / 2, -d / 2, d / 2, leg_h, seat_h - 0.12))  # base
    inner = w - 2 * arm_w
    cw = (inner - 0.02 * (cushions - 1)) / cushions
    for i in range(cushions):  # seat cushions
        x0 = -inner / 2 + i * (cw + 0.02)
        parts.append(_slab(x0, x0 + cw, -d / 2 + 0.02, d / 2 - back_t, seat_h - 0.12, seat_h))
    for sx in (-1, 1):  # arms
        x_out = sx * w / 2
        x_in = sx * (w / 2 - arm_w)
        parts.append(_slab(min(x_out, x_in), max(x_out, x_in), -d / 2, d / 2, leg_h, arm_h))
    parts.append(_slab(-w / 2, w / 2, d / 2 - back_t, d / 2, leg_h, h))  # back
    for i in range(cushions):  # back cushions
        x0 = -inner / 2 + i * (cw + 0.02)
        parts.append(_slab(x0, x0 + cw, d / 2 - back_t - 0.12, d / 2 - back_t, seat_h,
                           seat_h + (h - seat_h) * 0.8))
    return parts


def _table(w, d, h, top_t=0.04, leg_t=0.06, shelf=False, apron=True):
    parts = [_slab(-w / 2, w / 2, -d / 2, d / 2, h - top_t, h)]
    parts += _legs(w, d, h - top_t, leg_t, 0.04)
    if apron:
        parts.append(_slab(-w / 2 + 0.05, w / 2 - 0.05, -d / 2 + 0.05, d / 2 - 0.05,
                           h - top_t - 0.08, h - top_t))
    if shelf:
        parts.append(_slab(-w / 2 + 0.06, w / 2 - 0.06, -d / 2 + 0.06, d / 2 - 0.06,
                           0.08, 0.11))
    return parts


def _round_table(diameter, h, top_t=0.04, column_r=0.05, base_r=None, depth=None):
    r = diameter / 2
    parts = [_cyl(0, 0, h - top_t, h, r, 16), _cyl(0, 0, 0.03, h - top_t, column_r, 10),
             _cyl(0, 0, 0, 0.03, base_r or r * 0.55, 12)]
    if depth is not None:  # oval: scale y
        for p in parts:
            p.apply_scale((1.0, depth / diameter, 1.0))
    return parts


def _desk(w, d, h, pedestal=True, modesty=False):
    top_t = 0.035
    parts = [_slab(-w / 2, w / 2, -d / 2, d / 2, h - top_t, h)]
    if pedestal:
        pw = 0.42
        parts.append(_slab(-w / 2, -w / 2 + pw, -d / 2 + 0.02, d / 2, 0, h - top_t))
        parts += _drawer_fronts(-w / 2, -w / 2 + pw, 0.0, h - top_t, -d / 2 + 0.02, rows=3)
        for sy in (-1, 1):
            parts.append(_box(w / 2 - 0.05, sy * (d / 2 - 0.05), (h - top_t) / 2, 0.05, 0.05, h - top_t))
    else:
        parts += _legs(w, d, h - top_t, 0.05, 0.02)
    if modesty:
        parts.append(_slab(-w / 2 + 0.05, w / 2 - 0.05, d / 2 - 0.04, d / 2 - 0.02, h * 0.35, h - top_t))
    return parts


def _dressing_table(w, d, h, body_h=0.76, mirror_w=None, mirror_h=None):
    parts = _desk(w, d, body_h, pedestal=False)
    parts += _drawer_fronts(-w / 2 + 0.06, w / 2 - 0.06, body_h - 0.16, body_h - 0.035,
                            -d / 2 + 0.04, rows=1, cols=2)
    mw = mirror_w or w * 0.7
    mh = mirror_h or (h - body_h)
    yb = d / 2 - 0.04
    parts.append(_slab(-mw / 2, mw / 2, yb, d / 2, body_h, body_h + mh))  # mirror frame
    parts.append(_slab(-mw / 2 + 0.04, mw / 2 - 0.04, yb - 0.01, yb, body_h + 0.04,
                       body_h + mh - 0.04))  # glass
    return parts


def _case(w, d, h, plinth=0.08, doors=2, drawers=0, legs=False, cornice=0.0, handles="bar"):
    """A closed carcass with doors and/or drawers on the front (wardrobe, cabinet, ...)."""
    parts = []
    z0 = plinth
    if legs:
        parts += _legs(w, d, plinth, 0.05, 0.03, True)
    elif plinth > 0:
        parts.append(_slab(-w / 2 + 0.03, w / 2 - 0.03, -d / 2 + 0.05, d / 2, 0, plinth))
    top = h - cornice
    parts.append(_slab(-w / 2, w / 2, -d / 2 + 0.02, d / 2, z0, top))
    if cornice:
        parts.append(_slab(-w / 2, w / 2, -d / 2, d / 2, top, h))
    yf = -d / 2 + 0.02
    zd = z0
    if drawers:
        dh = min(0.2 * drawers, (top - z0) * (1.0 if not doors else 0.35))
        parts += _drawer_fronts(-w / 2, w / 2, z0, z0 + dh, yf, rows=drawers, cols=1 if w < 1.0 else 2)
        zd = z0 + dh
    if doors:
        gap = 0.01
        dw = (w - gap * (doors + 1)) / doors
        for i in range(doors):
            x0 = -w / 2 + gap + i * (dw + gap)
            parts.append(_slab(x0, x0 + dw, yf - 0.02, yf, zd + gap, top - gap))
            hx = x0 + dw - 0.06 if i % 2 == 0 else x0 + 0.06
            if handles == "bar":
                hz = min(0.5, (top - zd) * 0.2)
                zc = zd + (top - zd) * 0.5
                parts.append(_slab(hx - 0.012, hx + 0.012, yf - 0.045, yf - 0.02, zc - hz / 2, zc + hz / 2))
            else:
                parts.append(_box(hx, yf - 0.03, zd + (top - zd) * 0.7, 0.03, 0.02, 0.03))
    return parts


def _open_shelves(w, d, h, shelves=4, t=0.025, back=True, plinth=0.05):
    parts = [_slab(-w / 2, -w / 2 + t, -d / 2, d / 2, 0, h), _slab(w / 2 - t, w / 2, -d / 2, d / 2, 0, h),
             _slab(-w / 2 + t, w / 2 - t, -d / 2, d / 2, h - t, h),
             _slab(-w / 2 + t, w / 2 - t, -d / 2, d / 2, 0, plinth + t)]
    if back:
        parts.append(_slab(-w / 2 + t, w / 2 - t, d / 2 - 0.01, d / 2, plinth + t, h - t))
    for k in range(1, shelves):
        z = plinth + t + (h - t - plinth - t) * k / shelves
        parts.append(_slab(-w / 2 + t, w / 2 - t, -d / 2 + 0.01, d / 2 - 0.01, z - t / 2, z + t / 2))
    return parts


def _wall_shelf(w, d, h, boards=3, t=0.025):
    parts = [_slab(-w / 2, -w / 2 + t, -d / 2, d / 2, 0, h), _slab(w / 2 - t, w / 2, -d / 2, d / 2, 0, h)]
    for k in range(boards):
        z = t / 2 + (h - t) * k / max(boards - 1, 1)
        parts.append(_slab(-w / 2 + t, w / 2 - t, -d / 2, d / 2, z - t / 2, z + t / 2))
    return parts


def _tv_stand(w, d, h, legs=True, compartments=3, doors=False):
    leg_h = 0.1 if legs else 0.0
    parts = _legs(w, d, leg_h, 0.04, 0.04) if legs else []
    t = 0.03
    parts += [_slab(-w / 2, w / 2, -d / 2, d / 2, h - t, h), _slab(-w / 2, w / 2, -d / 2, d / 2, leg_h, leg_h + t),
              _slab(-w / 2 + t, w / 2 - t, d / 2 - 0.01, d / 2, leg_h + t, h - t)]
    for k in range(compartments + 1):
        x = -w / 2 + t / 2 + (w - t) * k / compartments
        parts.append(_slab(x - t / 2, x + t / 2, -d / 2, d / 2, leg_h + t, h - t))
    if doors:
        parts += _drawer_fronts(-w / 2, w / 2, leg_h + t, h - t, -d / 2, rows=1, cols=compartments)
    return parts


def _television(w, d, h, stand=True, bezel_d=0.05):
    if not stand:
        return [_slab(-w / 2, w / 2, -d / 2, d / 2, 0, h),
                _slab(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 - 0.0, -d / 2 + 0.005, 0.02, h - 0.02)]
    base_h, neck_h = 0.02, 0.06
    screen_z0 = base_h + neck_h
    return [_slab(-w * 0.2, w * 0.2, -d / 2, d / 2, 0, base_h),
            _slab(-0.04, 0.04, -0.015, 0.015 + 0.02, base_h, screen_z0 + 0.1),
            _slab(-w / 2, w / 2, -bezel_d / 2, bezel_d / 2, screen_z0, h)]


def _table_lamp(w, h, base="disc", shade_top=None, shade_h=None):
    r = w / 2
    shade_h = shade_h or h * 0.4
    shade_top = shade_top if shade_top is not None else r * 0.7
    parts = []
    if base == "disc":
        parts.append(_frustum(0, 0, 0, 0.03, r * 0.55, r * 0.5))
        stem_z0 = 0.03
    else:  # a ginger-jar body
        jar_h = (h - shade_h) * 0.6
        parts.append(_revolve([(0, 0), (r * 0.35, 0), (r * 0.6, jar_h * 0.5), (r * 0.3, jar_h), (0, jar_h)]))
        stem_z0 = jar_h
    parts.append(_cyl(0, 0, stem_z0, h - shade_h * 0.5, 0.012, 8))
    parts.append(_frustum(0, 0, h - shade_h, h, r, shade_top, 16))
    return parts


def _pendant_lamp(w, h, shade="cone"):
    r = w / 2
    canopy = _frustum(0, 0, h - 0.03, h, 0.06, 0.06)
    if shade == "cone":
        sh = min(h * 0.5, w * 0.8)
        body = _frustum(0, 0, 0, sh, r, r * 0.15, 16)
    elif shade == "dome":
        sh = min(h * 0.5, r)
        prof = [(0, 0)] + [(r * math.cos(a), sh * math.sin(a)) for a in np.linspace(0, math.pi / 2, 6)][:-1] + [(0, sh)]
        body = _revolve(prof, sections=16)
    else:  # drum
        sh = min(h * 0.5, w * 0.6)
        body = _cyl(0, 0, 0, sh, r, 16)
    cord = _cyl(0, 0, sh * 0.9, h - 0.02, 0.006, 6)
    return [canopy, cord, body]


def _ceiling_lamp(w, h, style="dome"):
    r = w / 2
    mount = _frustum(0, 0, h - 0.03, h, r * 0.35, r * 0.35)
    if style == "dome":
        prof = [(0, 0)] + [(r * math.cos(t), (h - 0.03) * math.sin(t)) for t in np.linspace(0, math.pi / 2, 6)][:-1] + [(0, h - 0.03)]
        body = _revolve(prof, sections=16)
    elif style == "flat":
        body = _cyl(0, 0, 0, h - 0.03, r, 16)
    else:  # drum with a diffuser
        body = _cyl(0, 0, 0.01, h - 0.03, r, 16)
        return [mount, body, _cyl(0, 0, 0, 0.01, r * 0.9, 16)]
    return [mount, body]


def _rug(w, d, h, round_=False):
    if round_:
        return [_cyl(0, 0, 0, h, w / 2, 20).apply_scale((1.0, d / w, 1.0))]
    return [_slab(-w / 2, w / 2, -d / 2, d / 2, 0, h)]


def _plant(w, h, pot_h=None, style="bush"):
    r = w / 2
    pot_h = pot_h or min(0.35, h * 0.3)
    parts = [_frustum(0, 0, 0, pot_h, r * 0.45, r * 0.6), _cyl(0, 0, pot_h - 0.02, pot_h + 0.01, r * 0.55, 12)]
    if style == "bush":
        fh = h - pot_h
        parts.append(_ellipsoid(0, 0, pot_h + fh * 0.5, r, r, fh * 0.5))
    elif style == "tree":
        fh = (h - pot_h) * 0.6
        parts.append(_cyl(0, 0, pot_h, h - fh * 0.8, 0.02, 6))
        parts.append(_ellipsoid(0, 0, h - fh / 2, r, r, fh / 2))
    else:  # tall leaves: three ellipsoids
        fh = h - pot_h
        for k, (dx, dy, s) in enumerate([(0, 0, 1.0), (r * 0.45, r * 0.2, 0.7), (-r * 0.4, -r * 0.25, 0.6)]):
            hh = fh * s
            parts.append(_ellipsoid(dx, dy, pot_h + hh / 2, r * 0.5, r * 0.5, hh / 2))
    return parts


def _stool(w, d, h, round_=True, legs=4, back_h=0.0):
    parts = []
    seat_t = 0.05
    if round_:
        parts.append(_cyl(0, 0, h - seat_t, h, w / 2, 16))
        for k in range(legs):
            a = 2 * math.pi * (k + 0.5) / legs
            parts.append(_cyl(0.7 * w / 2 * math.cos(a), 0.7 * d / 2 * math.sin(a), 0, h - seat_t, 0.018, 8))
    else:
        parts.append(_slab(-w / 2, w / 2, -d / 2, d / 2, h - seat_t, h))
        parts += _legs(w, d, h - seat_t, 0.04, 0.02)
    if back_h:
        parts.append(_slab(-w / 2 + 0.03, w / 2 - 0.03, d / 2 - 0.04, d / 2, h, h + back_h))
    return parts


def _nightstand(w, d, h, drawers=2, legs=True, open_shelf=False):
    leg_h = 0.1 if legs else 0.03
    parts = _legs(w, d, leg_h, 0.035, 0.02, True) if legs else [
        _slab(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.03, d / 2, 0, leg_h)]
    parts.append(_slab(-w / 2, w / 2, -d / 2 + 0.015, d / 2, leg_h, h))
    z_dr = leg_h
    if open_shelf:  # a dark recess suggested by a set-back shelf front
        parts.append(_slab(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.005, -d / 2 + 0.015, leg_h,
                           leg_h + 0.02))
        z_dr = leg_h + (h - leg_h) * 0.45
    parts += _drawer_fronts(-w / 2, w / 2, z_dr, h, -d / 2 + 0.015, rows=drawers)
    return parts


# class -> its variants (builders of part lists). Sizes in metres: w along x, d along y, h along z.
def _catalogue() -> dict[str, list[Callable[[], list]]]:
    return {
        "armchair": [lambda: _armchair(0.85, 0.85, 0.85),
                     lambda: _armchair(1.0, 0.9, 0.75, seat_h=0.4, arm_h=0.58, arm_w=0.18),
                     lambda: _armchair(0.75, 0.8, 1.05, arm_w=0.1, back_t=0.14)],
        "bookshelf": [lambda: _open_shelves(0.9, 0.35, 1.9, shelves=5),
                      lambda: _open_shelves(1.4, 0.35, 1.1, shelves=3),
                      lambda: _open_shelves(0.55, 0.3, 2.0, shelves=6)],
        "cabinet": [lambda: _case(1.0, 0.45, 0.9, doors=2),
                    lambda: _case(0.8, 0.45, 1.7, doors=2, drawers=2, cornice=0.03),
                    lambda: _case(1.6, 0.45, 0.7, doors=3, legs=True, handles="knob")],
        "ceiling_lamp": [lambda: _ceiling_lamp(0.5, 0.2, "dome"),
                         lambda: _ceiling_lamp(0.7, 0.1, "flat"),
                         lambda: _ceiling_lamp(0.45, 0.3, "drum")],
        "chair": [lambda: _chair(0.45, 0.5, 0.9),
                  lambda: _chair(0.45, 0.5, 1.05, back="slats", round_legs=True),
                  lambda: _chair(0.56, 0.55, 0.82, seat_h=0.44)],
        "children_cabinet": [lambda: _case(0.8, 0.4, 1.0, plinth=0.1, doors=0, drawers=4, legs=True, handles="knob"),
                             lambda: _case(1.2, 0.45, 0.8, plinth=0.08, doors=0, drawers=3),
                             lambda: _case(0.6, 0.4, 1.2, doors=1, drawers=2, legs=True, handles="knob")],
        "coffee_table": [lambda: _table(1.1, 0.6, 0.42, leg_t=0.05, shelf=True, apron=False),
                         lambda: _round_table(0.8, 0.4, top_t=0.05, column_r=0.08, base_r=0.3),
                         lambda: _table(0.8, 0.8, 0.38, top_t=0.06, leg_t=0.07, apron=False)],
        "desk": [lambda: _desk(1.4, 0.7, 0.76, pedestal=True),
                 lambda: _desk(1.1, 0.55, 0.75, pedestal=False, modesty=True),
                 lambda: _desk(1.6, 0.8, 0.74, pedestal=True, modesty=True)],
        "double_bed": [lambda: _bed(1.7, 2.1, 1.05),
                       lambda: _bed(1.8, 2.15, 1.15, foot_h=0.5),
                       lambda: _bed(2.0, 2.1, 0.85, frame_h=0.22, leg_h=0.05)],
        "dressing_chair": [lambda: _stool(0.42, 0.42, 0.46, round_=True, back_h=0.3),
                           lambda: _stool(0.6, 0.38, 0.46, round_=False),
                           lambda: _chair(0.44, 0.46, 0.8, seat_h=0.46, round_legs=True)],
        "dressing_table": [lambda: _dressing_table(1.0, 0.45, 1.5),
                           lambda: _dressing_table(1.2, 0.5, 1.1, mirror_h=0.35),
                           lambda: _dressing_table(0.9, 0.42, 1.7, mirror_w=0.5)],
        "kids_bed": [lambda: _bed(1.0, 1.9, 0.8, frame_h=0.28, pillows=1, rail=True),
                     lambda: _bed(0.9, 1.7, 0.7, frame_h=0.25, foot_h=0.55, pillows=1),
                     lambda: _bed(1.2, 2.0, 0.9, frame_h=0.3, pillows=1, rail=True, foot_h=0.45)],
        "nightstand": [lambda: _nightstand(0.5, 0.4, 0.55),
                       lambda: _nightstand(0.45, 0.4, 0.62, drawers=1, open_shelf=True),
                       lambda: _nightstand(0.6, 0.45, 0.5, drawers=2, legs=False)],
        "pendant_lamp": [lambda: _pendant_lamp(0.4, 0.8, "cone"),
                         lambda: _pendant_lamp(0.5, 0.6, "dome"),
                         lambda: _pendant_lamp(0.35, 1.1, "drum")],
        "shelf": [lambda: _wall_shelf(1.0, 0.28, 0.6, boards=3),
                  lambda: _open_shelves(0.8, 0.32, 0.8, shelves=2, plinth=0.0),
                  lambda: _wall_shelf(1.4, 0.25, 0.35, boards=2)],
        "single_bed": [lambda: _bed(1.0, 2.05, 0.9, pillows=1),
                       lambda: _bed(0.95, 2.0, 0.75, frame_h=0.3, foot_h=0.45, pillows=1),
                       lambda: _bed(1.2, 2.1, 1.0, frame_h=0.35, pillows=1)],
        "sofa": [lambda: _armchair(2.0, 0.9, 0.85, cushions=3),
                 lambda: _armchair(1.5, 0.85, 0.85, cushions=2),
                 lambda: _armchair(2.4, 0.95, 0.75, seat_h=0.4, arm_h=0.55, arm_w=0.2, cushions=3)],
        "stool": [lambda: _stool(0.38, 0.38, 0.45, round_=True, legs=3),
                  lambda: _stool(0.4, 0.4, 0.46, round_=False),
                  lambda: _stool(0.35, 0.35, 0.7, round_=True, legs=4)],
        "table": [lambda: _table(1.4, 0.8, 0.75),
                  lambda: _round_table(1.0, 0.75),
                  lambda: _table(1.9, 0.9, 0.76, leg_t=0.08)],
        "tv_stand": [lambda: _tv_stand(1.6, 0.45, 0.5),
                     lambda: _tv_stand(1.2, 0.4, 0.6, legs=False, compartments=2, doors=True),
                     lambda: _tv_stand(2.0, 0.42, 0.42, compartments=4)],
        "wardrobe": [lambda: _case(1.2, 0.6, 2.1, plinth=0.08, doors=2, cornice=0.04),
                     lambda: _case(0.6, 0.6, 2.0, plinth=0.08, doors=1),
                     lambda: _case(1.8, 0.62, 2.2, plinth=0.1, doors=3, drawers=2, cornice=0.05)],
        "table_lamp": [lambda: _table_lamp(0.3, 0.5),
                       lambda: _table_lamp(0.22, 0.65, shade_top=0.08, shade_h=0.22),
                       lambda: _table_lamp(0.4, 0.55, base="jar", shade_top=0.2)],
        "television": [lambda: _television(1.1, 0.22, 0.72),
                       lambda: _television(1.25, 0.06, 0.72, stand=False),
                       lambda: _television(0.8, 0.2, 0.55)],
        "rug": [lambda: _rug(2.0, 1.4, 0.01),
                lambda: _rug(1.6, 1.6, 0.01, round_=True),
                lambda: _rug(0.8, 2.2, 0.01)],
        "plant": [lambda: _plant(0.5, 1.0, style="bush"),
                  lambda: _plant(0.4, 1.6, style="tree"),
                  lambda: _plant(0.45, 0.7, style="leaves")],
    }


def build_catalogue() -> dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """Build every variant: ``class -> [(unit vertices (V, 3), faces (F, 3), size (3,))]``."""
    import trimesh

    out = {}
    catalogue = _catalogue()
    missing = [c for c in vocab.OBJECT_CLASSES[1:] if c not in catalogue]
    if missing:
        raise RuntimeError(f"mesh catalogue lacks classes {missing}")
    for cls in vocab.OBJECT_CLASSES[1:]:
        items = []
        for build in catalogue[cls]:
            mesh = trimesh.util.concatenate(build())
            lo, hi = mesh.bounds
            size = hi - lo
            unit = (np.asarray(mesh.vertices) - (lo + hi) / 2) / size
            items.append((unit, np.asarray(mesh.faces, dtype=np.int64), size))
        out[cls] = items
    return out


def write_library(out_dir: str | Path = DEFAULT_MESH_DIR) -> Path:
    """Generate all meshes into ``out_dir`` (binary PLY + ``index.json``); returns the index."""
    import trimesh

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for cls, items in build_catalogue().items():
        for k, (unit, faces, size) in enumerate(items):
            name = f"{cls}_{k}"
            mesh = trimesh.Trimesh(unit.astype(np.float32), faces, process=False)
            (out_dir / f"{name}.ply").write_bytes(mesh.export(file_type="ply", encoding="binary"))
            entries.append({
                "name": name, "class": cls, "file": f"{name}.ply",
                "reference_size": [round(float(v), 4) for v in size],
                "bbox": [[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]],
                "vertices": int(len(unit)), "faces": int(len(faces)),
            })
    index = {
        "format": MESH_INDEX_FORMAT,
        "conventions": "canonical pose: front faces -Y, Z up, vertices fitted to the unit box "
                       "[-0.5, 0.5]^3 (bbox); reference_size = designed size in metres (w, d, h)",
        "generator": "python -m pipeline.render.mesh_catalogue",
        "meshes": entries,
    }
    path = out_dir / "index.json"
    path.write_text(json.dumps(index, indent=1) + "\n", encoding="utf-8")
    _load_library.cache_clear()
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.render.mesh_catalogue",
                                     description="Generate the procedural furniture meshes.")
    parser.add_argument("--out", default=str(DEFAULT_MESH_DIR), help="output folder (default: %(default)s)")
    args = parser.parse_args(argv)
    path = write_library(args.out)
    index = json.loads(path.read_text())
    n_faces = sum(e["faces"] for e in index["meshes"])
    print(f"wrote {len(index['meshes'])} meshes ({n_faces} triangles) to {path.parent}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
