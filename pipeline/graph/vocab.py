"""The fixed vocabulary: object classes, predicates and attributes.

Index 0 of each list is special and stable:

* ``OBJECT_CLASSES[0] == "__room__"``: the implicit room node of every graph. In rendered
  label images, 0 also means "no object / room shell", so a pixel's label *is* its class index.
* ``PREDICATES[0] == "__in_room__"``: the edge from every object to the room node.
* ``ATTRIBUTES[0] == "none"``.

Checkpoints and target EXRs store the vocabulary they were made with (:func:`vocabulary_dict`)
and are checked against it with :func:`check_vocabulary`.
"""
from __future__ import annotations

ROOM_CLASS = "__room__"
IN_ROOM = "__in_room__"
# Classes that hang from the ceiling: their top is where they are fixed; every other class
# stands on the floor or on a support.
HANGING_CLASSES = frozenset({"ceiling_lamp", "pendant_lamp"})
# Classes every training room stands with their back to a wall, facing into the room (beds by
# the headboard; pipeline.data.procedural).
WALL_CLASSES = frozenset({"double_bed", "single_bed", "kids_bed", "nightstand", "wardrobe",
                          "cabinet", "children_cabinet", "bookshelf", "shelf", "dressing_table",
                          "desk", "tv_stand", "sofa"})
# Classes round in plan and seen from the side: their width is their depth (every one of them
# in the training rooms), and a camera at eye height sees their full width in the silhouette
# but their depth only up to the front surface; the fit of a target's pixels completes it.
# (Ceiling lamps, pendant lamps and stools are round too, but seen from below or above, with
# both plan sides in view: squaring them lowered the fitted starts' 3D IoU.)
SQUARE_FOOTPRINT_CLASSES = frozenset({"plant", "table_lamp"})

# The 21 bedroom classes of 3D-FRONT-based systems (ATISS, DiffuScene, ...), then the small and
# support classes the paper's relations need ("a lamp on the night stand", "a TV on the stand").
FRONT_BEDROOM_CLASSES = (
    "armchair", "bookshelf", "cabinet", "ceiling_lamp", "chair", "children_cabinet",
    "coffee_table", "desk", "double_bed", "dressing_chair", "dressing_table", "kids_bed",
    "nightstand", "pendant_lamp", "shelf", "single_bed", "sofa", "stool", "table", "tv_stand",
    "wardrobe",
)
EXTRA_CLASSES = ("table_lamp", "television", "rug", "plant")
OBJECT_CLASSES: tuple[str, ...] = (ROOM_CLASS,) + FRONT_BEDROOM_CLASSES + EXTRA_CLASSES

# Supplementary Table 1 of the paper, plus the room edge. "X touching" reads as "the subject's
# X side touches the object": `a right touching b` means a stands left of b, its right side
# against b (see README, "Relations").
PREDICATES: tuple[str, ...] = (
    IN_ROOM,
    "left of", "right of", "behind", "in front of",
    "left touching", "right touching", "front touching", "behind touching",
    "inside", "surrounding", "on",
)

ATTRIBUTES: tuple[str, ...] = ("none", "tall", "short", "large", "small")

CLASS_INDEX = {name: i for i, name in enumerate(OBJECT_CLASSES)}
PREDICATE_INDEX = {name: i for i, name in enumerate(PREDICATES)}
ATTRIBUTE_INDEX = {name: i for i, name in enumerate(ATTRIBUTES)}

NUM_ANGLE_BINS = 24
ANGLE_BIN_DEGREES = 360.0 / NUM_ANGLE_BINS  # 15 degrees


def _choices(names) -> str:
    return ", ".join(repr(n) for n in names)


def class_index(name: str, *, where: str = "class") -> int:
    """Index of an object class, or a ValueError naming the allowed classes."""
    if name == ROOM_CLASS or name not in CLASS_INDEX:
        raise ValueError(
            f"{where}: unknown object class {name!r}; use one of {_choices(OBJECT_CLASSES[1:])}"
        )
    return CLASS_INDEX[name]


def predicate_index(name: str, *, where: str = "predicate") -> int:
    if name == IN_ROOM or name not in PREDICATE_INDEX:
        raise ValueError(
            f"{where}: unknown predicate {name!r}; use one of {_choices(PREDICATES[1:])} "
            f"(the {IN_ROOM!r} edges are added automatically)"
        )
    return PREDICATE_INDEX[name]


def attribute_index(name: str, *, where: str = "attribute") -> int:
    if name not in ATTRIBUTE_INDEX:
        raise ValueError(f"{where}: unknown attribute {name!r}; use one of {_choices(ATTRIBUTES)}")
    return ATTRIBUTE_INDEX[name]


def vocabulary_dict() -> dict:
    """The vocabulary as plain lists, for checkpoints and EXR headers."""
    return {
        "object_classes": list(OBJECT_CLASSES),
        "predicates": list(PREDICATES),
        "attributes": list(ATTRIBUTES),
        "num_angle_bins": NUM_ANGLE_BINS,
    }


def check_vocabulary(stored: dict, *, source: str) -> None:
    """Raise a ValueError when a stored vocabulary differs from this code's."""
    current = vocabulary_dict()
    for key, value in current.items():
        if key not in stored:
            raise ValueError(f"{source}: vocabulary lacks {key!r}; it was made by another program")
        if isinstance(value, list) and not isinstance(stored[key], (list, tuple)):
            raise ValueError(f"{source}: vocabulary {key!r} must be a list of names, got "
                             f"{type(stored[key]).__name__}; it was made by another program")
        if list(stored[key]) != value if isinstance(value, list) else stored[key] != value:
            raise ValueError(
                f"{source}: its vocabulary {key!r} does not match this version of sln-mitsuba "
                f"({len(stored[key]) if isinstance(stored[key], list) else stored[key]} vs "
                f"{len(value) if isinstance(value, list) else value} entries); "
                "re-create it with this version"
            )
