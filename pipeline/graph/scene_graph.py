"""Scene graphs: objects with attributes, and (subject, predicate, object) relations.

The room node is implicit: it is never listed in ``objects`` and the ``__in_room__`` edges are
never listed in ``relations``; :meth:`SceneGraph.to_indices` appends both for the network.

JSON form (``"format": "sln-scene-graph/1"``)::

    {"format": "sln-scene-graph/1",
     "objects": [{"class": "double_bed", "attribute": "none"}, {"class": "nightstand"}],
     "relations": [[1, "left touching", 0]]}

Word form (same key names; objects are ``"[attribute ]class[:tag]"`` strings, relations name
them)::

    {"objects": ["double_bed", "nightstand:1", "nightstand:2", "tall wardrobe"],
     "relations": [["nightstand:1", "right touching", "double_bed"], ...]}
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from . import vocab
from ..errors import MAX_OBJECTS, MAX_RELATIONS, InputError, short_repr

SCENE_GRAPH_FORMAT = "sln-scene-graph/1"


@dataclass(frozen=True)
class GraphObject:
    """One node: an object class and an optional attribute (``"none"`` by default)."""

    cls: str
    attribute: str = "none"


@dataclass(frozen=True)
class SceneGraph:
    """A validated scene graph.

    Members:
        objects: the O object nodes (room node excluded).
        relations: T triples ``(subject, predicate, object)`` with indices into ``objects`` and
            predicate names from :data:`pipeline.graph.vocab.PREDICATES` (never ``__in_room__``).
    """

    objects: tuple[GraphObject, ...]
    relations: tuple[tuple[int, str, int], ...] = field(default_factory=tuple)

    def __post_init__(self):
        # Store tuples even when given lists, so graphs are hashable and never share the
        # caller's mutable containers.
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(
            self, "relations", tuple((int(s), str(p), int(o)) for s, p, o in self.relations)
        )
        self.validate()

    def __hash__(self) -> int:
        # Graphs key per-graph caches (the repair's plan); hashing every object and triple on
        # each lookup was a tenth of the post-processing time of a sampled batch. The hash is
        # computed once and never pickled (string hashes differ between processes).
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hash((self.objects, self.relations))
            object.__setattr__(self, "_hash", cached)
        return cached

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)

    # ----------------------------------------------------------------------------- validation
    def validate(self) -> None:
        if not self.objects:
            raise InputError("scene graph: 'objects' is empty; list at least one object")
        _check_counts(len(self.objects), len(self.relations))
        for i, node in enumerate(self.objects):
            _check(vocab.class_index, node.cls, f"scene graph: objects[{i}].class")
            _check(vocab.attribute_index, node.attribute, f"scene graph: objects[{i}].attribute")
        seen = set()
        n = len(self.objects)
        for t, (s, p, o) in enumerate(self.relations):
            where = f"scene graph: relations[{t}]"
            _check(vocab.predicate_index, p, where)
            for role, idx in (("subject", s), ("object", o)):
                if not 0 <= idx < n:
                    raise InputError(
                        f"{where}: {role} index {idx} is out of range; objects are numbered "
                        f"0..{n - 1}"
                    )
            if s == o:
                raise InputError(f"{where}: object {s} is related to itself; relate two objects")
            if (s, p, o) in seen:
                raise InputError(f"{where}: duplicate relation {[s, p, o]}; list each once")
            seen.add((s, p, o))
        self._check_contradictions()

    def _check_contradictions(self) -> None:
        """Relations that cannot all hold at once (see :data:`ORDERS`): an InputError naming
        them, e.g. ``relations 0 (a left of b) and 3 (b left of a) contradict each other``."""
        for order, (what, edges) in ORDERS.items():
            succ: dict[int, list[tuple[int, int]]] = {}
            for t, (s, p, o) in enumerate(self.relations):
                flip = edges.get(p)
                if flip is not None:
                    a, b = (o, s) if flip else (s, o)
                    succ.setdefault(a, []).append((b, t))
            if not succ:
                continue
            cycle = _find_cycle(succ)
            if cycle:
                names = [f"{t} ({self._name(self.relations[t][0])} {self.relations[t][1]} "
                         f"{self._name(self.relations[t][2])})" for t in sorted(cycle)]
                listed = (" and ".join(names) if len(names) == 2
                          else ", ".join(names[:-1]) + " and " + names[-1])
                raise InputError(f"scene graph: relations {listed} contradict each other ("
                                 f"{what}); drop one")

    def _name(self, i: int) -> str:
        cls = self.objects[i].cls
        same = sum(1 for o in self.objects if o.cls == cls)
        return f"{cls}#{i}" if same > 1 else cls

    # ------------------------------------------------------------------------------- tensors
    @property
    def num_objects(self) -> int:
        return len(self.objects)

    def to_indices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integer form for the network, with the room node appended.

        Returns:
            classes: (O + 1,) int64 class indices; the last entry is ``__room__`` (0).
            attributes: (O + 1,) int64 attribute indices; the room's is ``none``.
            triples: (T + O, 3) int64 rows ``(subject, predicate, object)``: the T relations,
                then one ``__in_room__`` edge from every object to the room node (index O).
        """
        n = self.num_objects
        classes = np.array([vocab.CLASS_INDEX[o.cls] for o in self.objects] + [0], np.int64)
        attributes = np.array(
            [vocab.ATTRIBUTE_INDEX[o.attribute] for o in self.objects] + [0], np.int64
        )
        rel = [(s, vocab.PREDICATE_INDEX[p], o) for s, p, o in self.relations]
        rel += [(i, vocab.PREDICATE_INDEX[vocab.IN_ROOM], n) for i in range(n)]
        return classes, attributes, np.array(rel, np.int64).reshape(-1, 3)

    def with_attributes(self, attributes: Sequence[str]) -> "SceneGraph":
        """A copy with the given per-object attributes."""
        objs = tuple(GraphObject(o.cls, a) for o, a in zip(self.objects, attributes, strict=True))
        return SceneGraph(objs, self.relations)

    # ---------------------------------------------------------------------------------- JSON
    def to_json(self) -> dict:
        return {
            "format": SCENE_GRAPH_FORMAT,
            "objects": [{"class": o.cls, "attribute": o.attribute} for o in self.objects],
            "relations": [[s, p, o] for s, p, o in self.relations],
        }

    @classmethod
    def from_json(cls, data: Any) -> "SceneGraph":
        """Parse the JSON or word form; raises InputError naming the bad field."""
        if not isinstance(data, dict):
            raise InputError(
                f"scene graph: expected a JSON object with 'objects' and 'relations', got "
                f"{type(data).__name__}"
            )
        fmt = data.get("format", SCENE_GRAPH_FORMAT)
        if fmt != SCENE_GRAPH_FORMAT:
            raise InputError(f"scene graph: unsupported format {short_repr(fmt)}; expected "
                             f"{SCENE_GRAPH_FORMAT!r}")
        if "objects" not in data:
            raise InputError("scene graph: missing key 'objects'; add a list of objects")
        objects = data["objects"]
        relations = data.get("relations", [])
        if not isinstance(objects, list):
            raise InputError("scene graph: 'objects' must be a list")
        if not isinstance(relations, list):
            raise InputError("scene graph: 'relations' must be a list of [subject, predicate, object]")
        if "room" in data or any(isinstance(o, dict) and "box" in o for o in objects[:MAX_OBJECTS]):
            raise InputError("scene graph: this is a layout (it has a room and boxes), not a "
                             "scene graph; pass a scene graph, or print a layout's graph with "
                             "`python -m pipeline relations LAYOUT.json`")
        _check_counts(len(objects), len(relations))
        if objects and all(isinstance(o, str) for o in objects):
            return cls.from_words(objects, relations)
        nodes = []
        for i, item in enumerate(objects):
            if not isinstance(item, dict) or "class" not in item:
                raise InputError(
                    f"scene graph: objects[{i}] must be {{\"class\": ..., \"attribute\": ...}} "
                    f"or a word like 'nightstand:1', got {short_repr(item)}"
                )
            cls_name, attribute = item["class"], item.get("attribute", "none")
            for key, value in (("class", cls_name), ("attribute", attribute)):
                if not isinstance(value, str):
                    raise InputError(f"scene graph: objects[{i}].{key} must be a name (a "
                                     f"string), got {short_repr(value)}")
            nodes.append(GraphObject(cls_name, attribute))
        triples = []
        for t, rel in enumerate(relations):
            if (not isinstance(rel, (list, tuple)) or len(rel) != 3
                    or not isinstance(rel[0], int) or not isinstance(rel[2], int)
                    or isinstance(rel[0], bool) or isinstance(rel[2], bool)  # True is an int
                    or not isinstance(rel[1], str)):
                raise InputError(
                    f"scene graph: relations[{t}] must be [subject_index, predicate, "
                    f"object_index], got {short_repr(rel)}"
                )
            triples.append((rel[0], rel[1], rel[2]))
        return cls(tuple(nodes), tuple(triples))

    @classmethod
    def from_words(cls, objects: Iterable[str], relations: Iterable[Sequence[str]]) -> "SceneGraph":
        """Build from names like ``"tall wardrobe"`` or ``"nightstand:2"`` and name triples."""
        nodes, index = [], {}
        for i, word in enumerate(objects):
            name = word.strip()
            parts = name.split()
            attribute = "none"
            if len(parts) == 2:
                attribute, name_only = parts
            elif len(parts) == 1:
                name_only = parts[0]
            else:
                raise InputError(
                    f"scene graph: objects[{i}] {word!r} must be '[attribute ]class[:tag]'"
                )
            cls_name = name_only.split(":", 1)[0]
            key = name_only if len(parts) == 1 else name_only
            if key in index or word in index:
                raise InputError(
                    f"scene graph: objects[{i}] name {word!r} is used twice; tag them "
                    f"'{cls_name}:1', '{cls_name}:2'"
                )
            index[key] = i
            index[word.strip()] = i
            nodes.append(GraphObject(cls_name, attribute))
        triples = []
        for t, rel in enumerate(relations):
            if not isinstance(rel, (list, tuple)) or len(rel) != 3 or not all(
                isinstance(x, str) for x in rel
            ):
                raise InputError(
                    f"scene graph: relations[{t}] must be [subject_name, predicate, "
                    f"object_name], got {short_repr(rel)}"
                )
            s, p, o = rel
            for role, name in (("subject", s), ("object", o)):
                if name not in index:
                    raise InputError(
                        f"scene graph: relations[{t}] {role} {name!r} is not among the objects "
                        f"{sorted(set(index))}"
                    )
            triples.append((index[s], p, index[o]))
        return cls(tuple(nodes), tuple(triples))


# Relations that order their two objects: a cycle of such edges cannot hold. Each entry is
# (what the order means, {predicate: False if subject < object, True if object < subject}).
# "X touching" names the subject's side (docs/relations.md): "a right touching b" puts a at
# smaller X, like "a left of b". Containment is strict: "on" and "inside" nest the subject's
# footprint strictly inside the object's, "surrounding" the object's inside the subject's.
ORDERS: dict[str, tuple[str, dict[str, bool]]] = {
    "x": ("they would put an object both left and right of another along X",
          {"left of": False, "right touching": False, "right of": True, "left touching": True}),
    "y": ("they would put an object both in front of and behind another along Y",
          {"in front of": False, "behind touching": False, "behind": True,
           "front touching": True}),
    "nesting": ("on, inside and surrounding nest footprints strictly; no object can be "
                "nested in itself",
                {"on": False, "inside": False, "surrounding": True}),
}


def _find_cycle(succ: dict[int, list[tuple[int, int]]]) -> list[int]:
    """The relation indices of one directed cycle of ``succ`` (node -> [(next, relation)]), or
    [] when there is none. Iterative depth-first search."""
    state: dict[int, int] = {}  # 1: on the current path, 2: done
    for root in sorted(succ):
        if state.get(root):
            continue
        path_nodes, path_edges = [root], []
        iters = [iter(succ.get(root, ()))]
        state[root] = 1
        while iters:
            step = next(iters[-1], None)
            if step is None:
                state[path_nodes.pop()] = 2
                iters.pop()
                if path_edges:
                    path_edges.pop()
                continue
            nxt, t = step
            if state.get(nxt) == 1:
                start = path_nodes.index(nxt)
                return path_edges[start:] + [t]
            if not state.get(nxt):
                state[nxt] = 1
                path_nodes.append(nxt)
                path_edges.append(t)
                iters.append(iter(succ.get(nxt, ())))
    return []


def _check_counts(objects: int, relations: int) -> None:
    if objects > MAX_OBJECTS:
        raise InputError(f"scene graph: {objects} objects; the limit is {MAX_OBJECTS}")
    if relations > MAX_RELATIONS:
        raise InputError(f"scene graph: {relations} relations; the limit is {MAX_RELATIONS}")


def _check(fn, value, where: str) -> None:
    try:
        fn(value, where=where)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def load_scene_graph(path) -> SceneGraph:
    """Read a scene graph JSON file (either form)."""
    from ..errors import read_json_file

    data = read_json_file(path, what="scene graph")
    try:
        return SceneGraph.from_json(data)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
