"""The grammar: lexed sentences -> scene graph (:func:`parse_text`); see :mod:`pipeline.graph.text`."""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable

from ...errors import InputError
from ..scene_graph import GraphObject, SceneGraph
from .lexicon import (FACING_PHRASES, LAMP, ROOM_NOUNS, SENTENCE_ENDS, _Item, _NP, _Rel, _lex,
                      _plural, _tokens)
from .predicates import BEDS, merge
from .roomparts import strip_room_parts


# ---------------------------------------------------------------------------------- parsing
@dataclass
class _Group:
    ids: list[int]
    fresh: bool            # introduced by an indefinite phrase in this clause, not yet related
    distributive: bool     # each X / both X / each of them
    one_each: bool = False  # "two lamps, one on each nightstand"
    bare_plural: bool = False  # "lamps" with no count
    np: _NP | None = None
    parts: list[list[int]] | None = None  # conjuncts of "a bed, a desk and a chair"


@dataclass(frozen=True)
class ParsedText:
    """The result of :func:`parse_text`.

    Members:
        graph: the scene graph (objects in order of mention).
        names: per object a readable name such as ``"nightstand#2"`` (2nd nightstand).
        notes: readings the parser chose that the text left open (lamp class, the side of a
            side-less "next to", room phrases), one sentence each.
    """

    graph: SceneGraph
    names: tuple[str, ...]
    notes: tuple[str, ...] = field(default_factory=tuple)


class _Parser:
    def __init__(self):
        self.classes: list[str] = []
        self.attributes: list[str] = []
        self.rels: list[tuple[int, _Rel, int]] = []
        self.history: list[list[int]] = []   # groups in order of mention
        self.notes: list[str] = []

    # ------------------------------------------------------------------ objects and references
    def new(self, cls: str, attribute: str) -> int:
        self.classes.append(cls)
        self.attributes.append(attribute)
        return len(self.classes) - 1

    def mention(self, ids: list[int]) -> None:
        self.history.append(list(ids))

    def name(self, i: int) -> str:
        cls = self.classes[i]
        k = sum(1 for c in self.classes[:i + 1] if c == cls)
        return f"{'lamp' if cls == LAMP else cls}#{k}"

    def resolve_np(self, np: _NP, raw: str, *, head: _Group | None, exclude: set[int]) -> _Group:
        if np.pronoun is not None:
            return self.resolve_pronoun(np, raw, head=head, exclude=exclude)
        noun = np.noun
        if np.det in (None, "indef", "some") and (np.ordinal is None or np.det == "indef"):
            # "a second lamp" is one more lamp; "some chairs" / "chairs" give no count
            if noun.plural and np.count is None and np.det in (None, "some"):
                ids = [self.new(noun.cls, np.attribute)]
                return _Group(ids, fresh=True, distributive=False, bare_plural=True, np=np)
            count = np.count if np.count is not None else 1
            ids = [self.new(noun.cls, np.attribute) for _ in range(count)]
            return _Group(ids, fresh=True, distributive=False, np=np)
        # definite / distributive: refer back
        cands = [i for i, c in enumerate(self.classes) if c in noun.family]
        if np.attribute != "none":
            matching = [i for i in cands if self.attributes[i] == np.attribute]
            if not matching:
                matching = [i for i in cands if self.attributes[i] == "none"]
            cands = matching
        if np.det == "each" or (np.det == "def" and noun.plural):
            if not cands:
                raise InputError(
                    f"text: {np.text!r} in {raw!r} refers to {noun.surface} but none was "
                    "mentioned before; introduce it first (e.g. 'two "
                    f"{_plural(noun.surface.split()[-1]) if not noun.plural else noun.surface}')"
                )
            if np.count is not None and np.count != len(cands):
                raise InputError(
                    f"text: {np.text!r} in {raw!r} names {np.count} but {len(cands)} were "
                    "mentioned; fix the count"
                )
            self._set_attr(cands, np)
            return _Group(cands, fresh=False, distributive=np.det == "each", np=np)
        if np.ordinal == "other":
            # "the other nightstand": the one not mentioned most recently
            recent = next((set(g) & set(cands) for g in reversed(self.history)
                           if set(g) & set(cands)), set())
            rest = [i for i in cands if i not in recent]
            if len(rest) != 1:
                raise InputError(
                    f"text: {np.text!r} in {raw!r} is ambiguous: {len(rest)} other "
                    f"{noun.surface} candidates; say 'the first/second {noun.surface}'"
                )
            self._set_attr(rest, np)
            return _Group(rest, fresh=False, distributive=False, np=np)
        if np.ordinal is not None:
            if not cands or (np.ordinal >= 0 and np.ordinal >= len(cands)):
                raise InputError(
                    f"text: {np.text!r} in {raw!r}: only {len(cands)} {noun.surface} "
                    "mentioned before; use an existing one"
                )
            pick = [cands[np.ordinal]]
            self._set_attr(pick, np)
            return _Group(pick, fresh=False, distributive=False, np=np)
        if not cands:  # "the desk" without an earlier desk introduces one
            return _Group([self.new(noun.cls, np.attribute)], fresh=True, distributive=False,
                          np=np)
        if len(cands) == 1:
            self._set_attr(cands, np)
            return _Group(cands, fresh=False, distributive=False, np=np)
        for group in reversed(self.history):
            hits = [i for i in group if i in cands]
            if len(hits) == 1:
                self._set_attr(hits, np)
                return _Group(hits, fresh=False, distributive=False, np=np)
            if hits:
                break
        raise InputError(
            f"text: {np.text!r} in {raw!r} is ambiguous: {len(cands)} "
            f"({', '.join(self.name(i) for i in cands)}) were mentioned; say 'each "
            f"{noun.surface}', 'the first {noun.surface}' or 'the second {noun.surface}'"
        )

    def _set_attr(self, ids: list[int], np: _NP) -> None:
        if np.attribute == "none":
            return
        for i in ids:
            if self.attributes[i] == "none":
                self.attributes[i] = np.attribute

    def resolve_pronoun(self, np: _NP, raw: str, *, head: _Group | None,
                        exclude: set[int]) -> _Group:
        kind = np.pronoun
        if head is not None and kind in ("it", "each_them", "them"):
            return _Group(list(head.ids), fresh=False, distributive=kind != "it" or
                          len(head.ids) > 1)
        for group in reversed(self.history):
            ids = [i for i in group if i not in exclude]
            if not ids:
                continue
            if kind == "it":
                if len(ids) == 1:
                    return _Group(ids, fresh=False, distributive=False)
                continue
            if len(ids) > 1:
                return _Group(ids, fresh=False, distributive=kind == "each_them")
        raise InputError(
            f"text: {np.text!r} in {raw!r} does not refer to anything mentioned before; name the "
            "object instead"
        )

    # ------------------------------------------------------------------------- relations
    def relate(self, subj: _Group, rel: _Rel, obj: _Group, raw: str) -> _Group:
        """Add rel between the groups, copying a fresh subject as distribution needs.

        Returns the (possibly enlarged) subject group."""
        if subj.parts and set(subj.ids) & set(obj.ids) and \
                not set(subj.parts[-1]) & set(obj.ids):
            subj = _split_for_it(subj)  # "a bed, two nightstands and a closet left of the bed"
        if subj.bare_plural:
            k = len(obj.ids) * (2 if rel.kind == "eachside" else 1)
            if k < 2:
                np = subj.np
                raise InputError(
                    f"text: {np.text!r} in {raw!r} gives no count; say how many (e.g. 'two "
                    f"{np.noun.surface}')"
                )
            subj.ids += [self._copy(subj.ids[0]) for _ in range(k - 1)]
            subj.one_each = True
            subj.bare_plural = False
        if rel.kind == "eachside":
            return self._each_side(subj, obj, raw)
        if rel.kind == "between":
            if len(obj.ids) != 2:
                raise InputError(
                    f"text: 'between' in {raw!r} needs two objects ('between the bed and the "
                    f"wardrobe', 'between them'), got {len(obj.ids)}"
                )
            a, b = obj.ids
            for s in subj.ids:
                if s in obj.ids:
                    raise InputError(f"text: {raw!r} puts {self.name(s)} between itself and another")
                # the axis is chosen at the end, from how a and b relate (see _between_axis)
                self.rels.append((s, _Rel("between", "first", other=b), a))
                self.rels.append((s, _Rel("between", "second", other=a), b))
            subj.fresh = False
            return subj
        if rel.kind == "around":
            if len(subj.ids) == 1 or len(obj.ids) != 1:
                rel = _Rel("surround")
            else:  # "four chairs around the table": one per side, in turn
                for k, s in enumerate(subj.ids):
                    if s == obj.ids[0]:
                        raise InputError(f"text: {raw!r} relates {self.name(s)} to itself")
                    side = ("left", "right", "front", "behind")[k % 4]
                    self.rels.append((s, _Rel("touch", side), obj.ids[0]))
                subj.fresh = False
                return subj
        pairs: list[tuple[int, int]]
        if obj.distributive and (subj.fresh or subj.one_each) and len(obj.ids) > 0:
            if subj.one_each and len(subj.ids) == len(obj.ids):
                pairs = list(zip(subj.ids, obj.ids))
            elif subj.fresh:
                per = list(subj.ids)
                pairs = [(s, obj.ids[0]) for s in per]
                for o in obj.ids[1:]:
                    copies = [self._copy(s) for s in per]
                    subj.ids += copies
                    pairs += [(s, o) for s in copies]
            else:
                raise InputError(
                    f"text: in {raw!r}, {len(subj.ids)} objects cannot go one on each of "
                    f"{len(obj.ids)}; make the counts match"
                )
        elif subj.one_each and len(subj.ids) == len(obj.ids):
            pairs = list(zip(subj.ids, obj.ids))
        else:
            pairs = [(s, o) for s in subj.ids for o in obj.ids]
        for s, o in pairs:
            if s == o:
                raise InputError(f"text: {raw!r} relates {self.name(s)} to itself")
            self.rels.append((s, rel, o))
        subj.fresh = False
        return subj

    def _copy(self, i: int) -> int:
        return self.new(self.classes[i], self.attributes[i])

    def _each_side(self, subj: _Group, obj: _Group, raw: str) -> _Group:
        need = 2 * len(obj.ids)
        if len(subj.ids) == need:
            members = list(subj.ids)
        elif len(subj.ids) == 1 and subj.fresh:
            members = list(subj.ids) + [self._copy(subj.ids[0]) for _ in range(need - 1)]
            subj.ids = members
        else:
            raise InputError(
                f"text: in {raw!r}, {len(subj.ids)} object(s) cannot be put one on each side of "
                f"{len(obj.ids)} object(s); use one (or two) per object"
            )
        k = 0
        for o in obj.ids:
            for side in ("left", "right"):
                s = members[k]
                k += 1
                if s == o:
                    raise InputError(f"text: {raw!r} relates {self.name(s)} to itself")
                self.rels.append((s, _Rel("touch", side), o))
        subj.fresh = False
        return subj

    # --------------------------------------------------------------------------- sentences
    def sentence(self, items: list[_Item], raw: str) -> None:
        subj: _Group | None = None      # the group relations apply to
        head: _Group | None = None      # the anchor of a with-clause
        with_mode = False
        rel: _Rel | None = None         # pending relation, waiting for its object
        last_obj: _Group | None = None
        last_rel_index: int | None = None  # index in self.rels of the last relation added
        room_subject = False
        prev_cat = None
        rel_text = ""
        between_first: _Group | None = None  # "between the bed and ..." waiting for its second
        fronted: tuple[_Rel, str] | None = None  # "Next to the bed (there is) a nightstand"
        fronted_obj: _Group | None = None
        items = items + [_Item("END", None, "")]
        for n, it in enumerate(items):
            cat = it.cat
            if rel is not None and cat == "AND" and items[n + 1].cat == "REL":
                continue  # "to the left of and touching the table"
            if rel is not None and rel.kind == "between" and between_first is not None and \
                    cat == "AND" and items[n + 1].cat == "NP":
                continue  # "between the bed and the wardrobe"
            if rel is not None and cat == "REL" and rel.kind == "dir" and not rel.implied and \
                    it.value.kind == "touch" and it.value.side is None:
                rel = _Rel("touch", rel.side)  # "left of and touching"
                rel_text = f"{rel_text} and {it.text}"
                continue
            if rel is not None and (cat not in ("NP", "ROOM", "ROOMREL") or rel.implied):
                # the relation named no object: "in front", "on each side", "on its left" (a
                # noun right after such a phrase starts a new noun phrase, never its object)
                if rel.kind == "between" and cat != "END" or rel.kind == "between" and \
                        self._pair_target(head if with_mode else None, subj) is None:
                    raise InputError(
                        f"text: 'between' in {raw!r} needs two objects ('between the bed and the "
                        "wardrobe', 'between them')"
                    )
                if rel.kind == "between":  # "with a nightstand in between"
                    start = len(self.rels)
                    target = self._pair_target(head if with_mode else None, subj)
                    subj = self.relate(subj, rel, target, raw)
                    last_rel_index, last_obj, rel = start, target, None
                elif rel.implied or rel.kind == "eachside" or cat == "END":
                    if rel.its and not with_mode:
                        subj = _split_for_it(subj)
                    target = self._implied_target(rel, head, with_mode, subj, raw, rel_text)
                    start = len(self.rels)
                    subj = self.relate(subj, rel, target, raw)
                    last_rel_index = start
                    last_obj = target
                    rel = None
                else:
                    raise InputError(
                        f"text: {rel_text!r} in {raw!r} is not followed by an object; say what it "
                        "relates to (e.g. '... of the bed')"
                    )
            if cat == "END" and fronted is not None:
                raise InputError(
                    f"text: {fronted[1]!r} in {raw!r} has no object before it to relate; start "
                    "with the object (e.g. 'a lamp is on the desk')")
            if cat == "NP":
                np: _NP = it.value
                if fronted is not None and fronted_obj is None and rel is None:
                    fronted_obj = self.resolve_np(np, raw, head=None, exclude=set())
                    self.mention(fronted_obj.ids)
                    prev_cat = "NP"
                    continue
                if rel is not None:
                    if np.pronoun == "it":
                        subj = _split_for_it(subj)
                    exclude = set(subj.ids) if subj is not None else set()
                    obj = self.resolve_np(np, raw, head=head if with_mode else None,
                                          exclude=exclude)
                    if rel.kind == "between" and between_first is None and len(obj.ids) == 1:
                        between_first = obj
                        self.mention(obj.ids)
                        prev_cat = "NP"
                        continue
                    if between_first is not None:
                        obj = _Group(between_first.ids + obj.ids, fresh=False, distributive=False)
                        between_first = None
                    start = len(self.rels)
                    subj = self.relate(subj, rel, obj, raw)
                    self.mention(obj.ids)
                    last_rel_index, last_obj, rel = start, obj, None
                elif np.pronoun == "one" and subj is not None:
                    subj.one_each = True
                elif np.pronoun == "each_them" and subj is not None and prev_cat == "AND":
                    subj.one_each = True   # "two lamps, each on a nightstand"
                else:
                    if prev_cat == "NP" and subj is not None:
                        raise InputError(
                            f"text: two object names in a row ({items[n - 1].text!r}, "
                            f"{it.text!r}) in {raw!r}; join them with 'and' or a relation"
                        )
                    exclude = set()
                    new = self.resolve_np(np, raw, head=head if with_mode else None,
                                          exclude=exclude)
                    if (prev_cat == "AND" and subj is not None and subj.fresh and new.fresh
                            and not with_mode and last_rel_index is None):
                        subj = _Group(subj.ids + new.ids, fresh=True, distributive=False,
                                      parts=(subj.parts or [list(subj.ids)]) + [new.ids])
                    else:
                        subj = new
                    self.mention(new.ids)
                    if subj is not new:
                        self.mention(subj.ids)  # "a bed and a desk. A chair between them"
                    if not with_mode:
                        head = subj
                        last_rel_index = None
                    if fronted is not None and fronted_obj is not None:
                        # "Above each nightstand there's a lamp": the relation comes first
                        subj = self.relate(subj, fronted[0], fronted_obj, raw)
                        head, fronted, fronted_obj = subj, None, None
            elif cat == "REL":
                if with_mode and prev_cat == "AND" and rel is None and head is not None and \
                        last_rel_index is not None:
                    # "a desk, which has a lamp on it, is behind the chair": back to the head
                    subj, with_mode, last_rel_index = head, False, None
                if it.text in FACING_PHRASES or it.value.kind == "pairwise" and \
                        it.value.side == "front":
                    self._note_facing(it.text)
                if subj is None and not with_mode and fronted is None and rel is None and \
                        it.value.kind != "pairwise":
                    fronted = (it.value, it.text)
                    prev_cat = cat
                    continue
                if subj is None:
                    raise InputError(
                        f"text: {it.text!r} in {raw!r} has no object before it to relate; start "
                        "with the object (e.g. 'a lamp is on the desk')"
                    )
                if it.value.kind == "pairwise":
                    start = len(self.rels)
                    subj = self._pairwise(subj, it.value, it.text, raw)
                    last_rel_index, last_obj = start, subj
                    prev_cat = cat
                    continue
                if subj.parts and rel is None and not with_mode and not it.verb and \
                        it.value.kind != "around":
                    subj = _split_for_it(subj)  # "a bed, a desk and a closet left of the bed"
                if not with_mode and rel is None and last_rel_index is not None and subj \
                        is not None and prev_cat == "AND" and it.value.kind == "touch" and \
                        it.value.side is None and last_obj is not None and \
                        items[n + 1].cat != "NP":
                    # "left of the bed and touching": touching the same object
                    subj = self.relate(subj, it.value, last_obj, raw)
                    continue
                side_mod = (it.value.implied and it.value.kind in ("dir", "touch")
                            and it.value.side is not None and last_rel_index is not None
                            and prev_cat == "NP" and rel is None)
                if side_mod and all(r.kind == "touch" and r.side is None
                                    for _, r, _ in self.rels[last_rel_index:]):
                    # "next to the bed on the left": the side of a side-less touching
                    self.rels[last_rel_index:] = [(s, _Rel("touch", it.value.side), o)
                                                  for s, _, o in self.rels[last_rel_index:]]
                    continue
                rel = it.value
                rel_text = it.text
            elif cat == "ROOMREL":
                if subj is None:  # "In the bedroom there is ...": every object is in the room
                    prev_cat = cat
                    continue
                if rel is not None:
                    raise InputError(
                        f"text: {rel_text!r} {it.text!r} in {raw!r}: walls, floor and corners are "
                        "not objects of the scene graph; relate objects to each other"
                    )
                self.notes.append(
                    f"{it.text!r}: read as the implicit in-room edge of "
                    f"{', '.join(self.name(i) for i in subj.ids)} (walls are not graph nodes)"
                )
            elif cat == "ROOM":
                if rel is not None:
                    self.notes.append(
                        f"{rel_text!r} {it.text!r}: read as the implicit in-room edge")
                    rel = None
                    continue
                room_subject = True
                subj = None
                head = None
            elif cat == "WITH":
                if room_subject and subj is None:
                    with_mode = False   # "the room has a bed": plain list of objects
                    continue
                if subj is None:
                    raise InputError(f"text: {it.text!r} in {raw!r} has no object before it")
                head = last_obj if (last_obj is not None and last_rel_index is not None
                                    and items[n - 1].text != ",") else subj
                with_mode = True
            elif cat == "WHICH":
                # "..., which ...": the clause is about the noun phrase just before
                if prev_cat == "NP" or (prev_cat == "AND" and items[n - 2].cat == "NP"):
                    if last_obj is not None and last_rel_index is not None:
                        subj = last_obj
                    head, with_mode, last_rel_index = subj, False, None
            # a room phrase closes its noun phrase like an object would ("a bed in the room, a
            # desk ..." continues the list)
            prev_cat = "NP" if cat == "ROOMREL" else cat

    def _note_facing(self, words: str) -> None:
        note = (f"{words!r}: read as 'in front of' (the camera looks at the back wall; what "
                "faces something stands in front of it)")
        if note not in self.notes:
            self.notes.append(note)

    def _pairwise(self, subj: _Group, rel: _Rel, words: str, raw: str) -> _Group:
        """"Two armchairs face each other", "two beds side by side": members in order."""
        if len(subj.ids) < 2:
            raise InputError(f"text: {words!r} in {raw!r} needs two or more objects before it "
                             "('two beds side by side', 'a sofa and an armchair face each other')")
        pair_rel = _Rel("touch", "left") if rel.side == "touch" else _Rel("dir", rel.side)
        for a, b in zip(subj.ids, subj.ids[1:]):
            self.rels.append((a, pair_rel, b))
        subj.fresh = False
        return subj

    def _pair_target(self, head: _Group | None, subj: _Group | None) -> _Group | None:
        """What a bare "in between" is between: the with-clause's head or the latest pair."""
        if head is not None:
            return head if len(head.ids) == 2 else None
        exclude = set(subj.ids) if subj is not None else set()
        for group in reversed(self.history):
            ids = [i for i in group if i not in exclude]
            if len(ids) > 1:
                return _Group(ids, fresh=False, distributive=False) if len(ids) == 2 else None
        return None

    def _implied_target(self, rel: _Rel, head, with_mode, subj, raw, rel_text) -> _Group:
        if with_mode and head is not None:
            return _Group(list(head.ids), fresh=False, distributive=len(head.ids) > 1)
        if rel.its:
            subj = _split_for_it(subj)
            exclude = set(subj.ids)
            return self.resolve_pronoun(_NP(None, None, "none", None, "it", None, "its"), raw,
                                        head=None, exclude=exclude)
        if rel.kind == "eachside" and subj is not None:
            # "Two nightstands, one on each side": of the bed, else of the latest single object
            seen = [i for g in reversed(self.history) for i in g if i not in subj.ids]
            beds = [i for i in seen if self.classes[i] in BEDS]
            singles = [g[0] for g in reversed(self.history) if len(g) == 1 and g[0] not in
                       subj.ids]
            pick = beds[:1] or singles[:1]
            if pick:
                self.notes.append(f"{rel_text!r} names no object: read as of '"
                                  f"{self.name(pick[0])}'")
                return _Group(pick, fresh=False, distributive=False)
        raise InputError(
            f"text: {rel_text!r} in {raw!r} names no object; say what it relates to (e.g. "
            "'on each side of the bed')"
        )

    # ----------------------------------------------------------------------------- finish
    def finish(self) -> ParsedText:
        if not self.classes:
            raise InputError("text: no objects found; describe at least one object, e.g. 'a bed'")
        rels = merge(self.rels, self.classes, self.notes, self.name)
        notes = list(self.notes)
        # lamps: on something -> table lamp, else a ceiling lamp
        lamp_names = {i: self.name(i) for i, c in enumerate(self.classes) if c == LAMP}
        for i, name in lamp_names.items():
            supports = [o for s, r, o in rels if s == i and r == "on"]
            self.classes[i] = "table_lamp" if supports else "ceiling_lamp"
            notes.append(
                f"'{name}' read as {self.classes[i]}"
                + (f" (it stands on {self.name(supports[0])})" if supports else
                   " (it stands on nothing)")
            )
        objects = tuple(GraphObject(c, a) for c, a in zip(self.classes, self.attributes))
        triples = list(dict.fromkeys(rels))
        graph = SceneGraph(objects, tuple(triples))
        names = tuple(self.name(i) for i in range(len(self.classes)))
        return ParsedText(graph, names, tuple(notes))


def _split_for_it(subj: _Group | None) -> _Group | None:
    """In "a bed, a nightstand next to it", "it" cannot be part of the subject: the relation
    belongs to the last conjunct alone."""
    if subj is None or not subj.parts:
        return subj
    return _Group(list(subj.parts[-1]), fresh=subj.fresh, distributive=False, np=subj.np)



def _sentences(text: str) -> Iterable[tuple[list[str], str]]:
    tokens = _tokens(text)
    raw_parts = [p.strip() for p in re.split(r"[.;!?:]+", text) if p.strip()]
    current: list[str] = []
    k = 0
    for t in tokens + ["."]:
        if t in SENTENCE_ENDS:
            if current:
                raw = raw_parts[k] if k < len(raw_parts) else " ".join(current)
                k += 1
                yield current, raw
            current = []
        else:
            current.append(t)


def parse_text(text: str) -> ParsedText:
    """Parse an English room description (see the module docstring for the grammar).

    Raises:
        InputError: quoting the words or phrase it cannot place and listing what it reads.
    """
    if not isinstance(text, str) or not text.strip():
        raise InputError("text: the description is empty; describe the room, e.g. 'a bed with a "
                         "nightstand on each side'")
    parser = _Parser()
    for words, raw in _sentences(text):
        if words[:2] in (["it", "is"], ["this", "is"]) and (words[2:3] in (["a"], ["an"]) or any(
                w in ROOM_NOUNS for w in words[2:5])):
            words = words[2:]   # "It's a small bedroom with ...", "It is a bed with ..."
        words, dropped = strip_room_parts(words)
        parser.notes += dropped
        if words:
            parser.sentence(_lex(words, raw), raw)
    return parser.finish()


def text_to_graph(text: str) -> SceneGraph:
    """The scene graph of :func:`parse_text`."""
    return parse_text(text).graph
