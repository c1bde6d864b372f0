"""Procedural bedrooms: an open, regenerable stand-in for the SUNCG bedrooms of the paper.

A room is furnished the way an interior designer would do it, by rules, not by sampling a
learned model:

* **Room.** Sides ``2.4 .. 7`` m, height ``2.5 .. 3.2`` m; one or two doors, each with a swing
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
* **Variety** (``GeneratorSettings.variety``, 0 by default and in the benchmark splits): extra
  arrangements for training rooms, each with a chance scaled by the knob: the bed's rug under
  the whole bed (the bed then stands *on* it) or apart at its foot, a sofa's rug clear of the
  sofa, a floor plant flush beside a piece of floor furniture, a table lamp on an armchair's
  side table. At 0 nothing extra is drawn.
* **Orientation.** Everything follows the walls (angle bins 0, 6, 12, 18); about
  ``off_axis_probability`` of the free-standing objects (chairs, stools, armchairs, plants,
  tables) are turned by one or two bins, and corner armchairs by 45 degrees.
* **Geometry.** Every object lies inside the room and stands on the floor (``z = 0``) unless it
  is supported (``on``) or hangs from the ceiling (top at the ceiling). Objects not meant to
  touch keep at least ``clearance_m`` (5 cm) apart, in 3D, so nothing interpenetrates except a
  supported object and its support (they share a plane) and the rug. Footprints are the
  axis-aligned bounds of the rotated footprint, as in :mod:`pipeline.data.relations`.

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

from typing import Iterable

import numpy as np

from ...errors import InputError
from ..layout import Layout
from .room import _Room, _draw_programme
from .settings import DEFAULT_SETTINGS, GENERATOR_VERSION, GeneratorSettings, _python_rng, room_seed


# ----------------------------------------------------------------------------- public API
def generate_room(seed: int | np.random.Generator, settings: GeneratorSettings | None = None
                  ) -> Layout:
    """One furnished bedroom (see the module docstring for the rules).

    Args:
        seed: an integer (same integer, same room) or a numpy Generator (one draw is taken).
        settings: generator knobs; :data:`DEFAULT_SETTINGS` when None.
    Returns:
        A validated :class:`~pipeline.data.layout.Layout` with ``min_objects .. max_objects``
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
    from ...errors import worker_ignores_interrupts

    with mp.get_context("spawn").Pool(workers, initializer=worker_ignores_interrupts) as pool:
        return [line for part in pool.imap(_json_chunk, jobs) for line in part]


__all__ = ["DEFAULT_SETTINGS", "GENERATOR_VERSION", "GeneratorSettings", "generate_json_lines",
           "generate_room", "generate_split_rooms", "layout_to_record", "room_seed"]
