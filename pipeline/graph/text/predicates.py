"""Phrase relations -> predicates of :data:`pipeline.graph.vocab.PREDICATES`.

The grammar (:mod:`.parser`) records what a sentence says as ``(subject, _Rel, object)``; this
module merges those per pair and turns each into a triple. Words the vocabulary has no
predicate for are mapped here, by the classes involved (see docs/applications.md):

* ``A above / over B``: ``(A, on, B)`` when B is something things stand on (a lamp above the
  nightstand); a hanging lamp above anything, or anything above a bed, sofa or rug, has its
  footprint within B's: ``(A, inside, B)``; a shelf or TV above a bed or sofa hangs on the wall
  behind it: ``(A, behind, B)``.
* ``A under / beneath / below B``: a rug under a bed lies at its foot, partly under it, which
  is how rugs and beds relate in the training graphs (touching, never "on"): ``(A, behind
  touching, B)``; a seat under a table or desk is tucked under it: ``(A, inside, B)``;
  otherwise B stands on A: ``(B, on, A)``.
* ``A facing / opposite / across from B``: ``(A, in front of, B)`` (the camera convention:
  the camera looks at the back wall, and what faces something stands in front of it).
"""
from __future__ import annotations

from .lexicon import FAMILIES, _Rel

_OPPOSITE = {"left": "right", "right": "left", "front": "behind", "behind": "front"}
_DIR_PRED = {"left": "left of", "right": "right of", "behind": "behind", "front": "in front of"}
# A touching B from B's left: A's right side touches B (vocab.py's reading).
_TOUCH_PRED = {"left": "right touching", "right": "left touching", "behind": "front touching",
               "front": "behind touching"}

HANGING = ("ceiling_lamp", "pendant_lamp")
SUPPORTS = ("nightstand", "desk", "cabinet", "children_cabinet", "dressing_table", "table",
            "coffee_table", "tv_stand", "shelf", "bookshelf", "wardrobe")
WALL_HUNG = ("shelf", "bookshelf", "television")
TABLES = ("desk", "table", "dressing_table", "coffee_table")
SEATS = ("chair", "stool", "dressing_chair")
BEDS = FAMILIES["bed"]


def map_relation(s: int, r: _Rel, o: int, classes: list[str],
                 notes: list[str], name) -> tuple[int, str, int]:
    """The triple of one resolved phrase relation (sides already chosen)."""
    if r.kind == "dir":
        return s, _DIR_PRED[r.side], o
    if r.kind == "touch":
        return s, _TOUCH_PRED[r.side], o
    if r.kind == "on":
        return s, "on", o
    if r.kind == "inside":
        return s, "inside", o
    if r.kind == "surround":
        return s, "surrounding", o
    if r.kind == "surrounded":
        return o, "surrounding", s
    cs, co = classes[s], classes[o]
    if r.kind == "under":
        if cs == "rug" and co in BEDS:
            notes.append(f"'{name(s)}' under '{name(o)}': read as at its foot, touching (a rug "
                         "partly under a bed)")
            return s, "behind touching", o
        if cs in SEATS and co in TABLES:
            notes.append(f"'{name(s)}' under '{name(o)}': read as tucked under it (inside)")
            return s, "inside", o
        return o, "on", s
    if r.kind == "above":
        if cs not in HANGING and co in SUPPORTS:
            return s, "on", o
        if cs in WALL_HUNG:
            notes.append(f"'{name(s)}' above '{name(o)}': read as on the wall behind it")
            return s, "behind", o
        notes.append(f"'{name(s)}' above '{name(o)}': read as hanging over it (its footprint "
                     "inside)")
        return s, "inside", o
    raise AssertionError(r)


def between_axis(rels, a: int, b: int) -> tuple[str | None, str | None]:
    """Sides for "S between a and b": (S's side of a, S's side of b).

    From a relation stated between a and b: when a is in front of b, S is behind a and in
    front of b; when a is left of b, S is right of a and left of b; (None, None) if none.
    """
    for s, r, o in rels:
        if r.kind not in ("dir", "touch") or r.side is None or {s, o} != {a, b}:
            continue
        side = r.side if s == a else _OPPOSITE[r.side]  # where a stands relative to b
        return _OPPOSITE[side], side
    return None, None


def merge(rels, classes: list[str], notes: list[str], name) -> list[tuple[int, str, int]]:
    """Turn the phrase relations into predicates (merging per pair, then resolving sides)."""
    by_pair: dict[tuple[int, int], list[_Rel]] = {}
    order: list[tuple[int, int]] = []
    for s, r, o in rels:
        if (s, o) not in by_pair:
            by_pair[(s, o)] = []
            order.append((s, o))
        by_pair[(s, o)].append(r)
    out: list[tuple[int, str, int]] = []
    used_sides: dict[int, int] = {}
    axis_noted: set[tuple[int, int]] = set()
    for s, o in order:
        rs = by_pair[(s, o)]
        sideless = [r for r in rs if r.kind == "touch" and r.side is None]
        sided = [r for r in rs if r.kind in ("dir", "touch") and r.side is not None]
        others = [r for r in rs if r.kind not in ("dir", "touch")]
        if sideless and sided:
            rs = [_Rel("touch", r.side) for r in sided] + others
        for r in rs:
            if r.kind == "between":
                first, second = (o, r.other) if r.side == "first" else (r.other, o)
                lo_side, hi_side = between_axis(rels, first, second)
                if lo_side is None:
                    lo_side, hi_side = "right", "left"
                    if (s, first) not in axis_noted:
                        axis_noted.add((s, first))
                        notes.append(
                            f"'{name(s)}' is between '{name(first)}' and '{name(second)}', "
                            "whose placement is not given: read left to right")
                r = _Rel("dir", lo_side if r.side == "first" else hi_side)
            if r.kind == "touch" and r.side is None:
                k = used_sides.get(o, 0)
                used_sides[o] = k + 1
                side = ("left", "right")[k % 2]
                notes.append(
                    f"'{name(s)}' touches '{name(o)}' with no side given: put on its {side} "
                    "(say 'on the left'/'on the right' to choose)")
                r = _Rel("touch", side)
            out.append(map_relation(s, r, o, classes, notes, name))
    return out


__all__ = ["between_axis", "map_relation", "merge"]
