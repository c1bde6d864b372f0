"""Plain English room descriptions -> scene graphs, by rules (no learned model, no downloads).

    >>> parse_text("A double bed with a nightstand on each side. A lamp is on each nightstand.")

gives a double bed, two nightstands (one touching each side of the bed) and two table lamps
(one on each nightstand). The parser reads a small, fixed grammar:

* **Objects** are noun phrases ``[determiner|count] [attribute] noun``: ``a``, ``an``, ``the``,
  ``one`` .. ``twelve`` or digits, ``a pair of``, ``each``/``every``/``both``/``all``; attributes
  ``tall`` (``high``), ``short`` (``low``), ``large`` (``big``, ``huge``), ``small`` (``little``,
  ``tiny``); nouns and their synonyms and plurals from :data:`NOUNS` (``night stand`` /
  ``bedside table`` -> nightstand, ``closet`` -> wardrobe, ``TV`` -> television, ``carpet`` ->
  rug, ``bed`` -> double_bed, ...).
* **Reference**: ``the bed`` names the bed already mentioned (any bed class) or, when none was,
  introduces one; ``the first/second/last nightstand`` pick by order of mention; ``each
  nightstand``, ``both nightstands``, ``the nightstands`` name all of them; ``the other
  nightstand`` the one not named most recently; ``a second lamp`` is one more lamp; ``it`` is the head
  of a ``with``/``has`` clause inside one, else the most recently mentioned single object other
  than the clause's subject; ``them``/``they``/``each of them`` the most recent group.
* **Relations** (subject A, object B), every predicate of :data:`pipeline.vocab.PREDICATES`:

  ============================================  ===========================================
  phrase                                        triple
  ============================================  ===========================================
  A is (to the / on the) left of B              (A, left of, B)
  A is (to the / on the) right of B             (A, right of, B)
  A is behind / in back of B                    (A, behind, B)
  A is in front of B                            (A, in front of, B)
  A is against/touching the left side of B,     (A, right touching, B): A stands left of B,
  A is on the left side of B,                   its right side against B (the paper's and
  A is next to/beside B on the left             vocab.py's reading of "X touching")
  ... the right side of B / on the right        (A, left touching, B)
  A is against the back of B                    (A, front touching, B): A behind B, its front
                                                against B
  A is against the front of B, at the foot of B (A, behind touching, B)
  A is on each side / either side of B          two copies of A, one (right touching) and one
                                                (left touching) B
  A is next to / beside / against / by B        touching with no side given: the sides of B
                                                are used in turn, left first (a note says so)
  A is left of B and touching it; ..., touching  a direction and a side-less "touching" of the
  it                                            same pair merge into one touching predicate
  A is on (top of) B                            (A, on, B)
  A is under / beneath / below B                (B, on, A)
  A is in / inside / within B                   (A, inside, B)
  A is around / surrounding B, A surrounds B    (A, surrounding, B)
  two or more A around B                        one A touching each side of B in turn: left,
                                                right, front, back ("four chairs around the
                                                table")
  A is surrounded by B                          (B, surrounding, A)
  A is between B and C / between them           A on the far side of B towards C: if B is
                                                in front of C, (A, behind, B) and (A, in front
                                                of, C); if B is left of C or nothing relates
                                                them, (A, right of, B) and (A, left of, C)
  A is tucked / pushed under B                  (A, inside, B) (a chair under a desk)
  ============================================  ===========================================

* A second relation in the same clause has the same subject: in ``a TV is on the stand in
  front of the sofa`` the TV is in front of the sofa.
* ``with``/``has`` attach objects to the noun phrase before them: ``a desk with a chair in
  front of it``; ``each nightstand has a lamp on it`` gives one lamp per nightstand. A fresh
  subject related to ``each X`` is copied once per X (``a lamp is on each nightstand``).
* ``lamp``/``light`` becomes ``table_lamp`` when it stands on another object, else
  ``ceiling_lamp`` (a note says so).
* Room phrases (``in the room``, ``against the wall``, ``on the floor``, ``in the corner``) are
  read as the implicit ``__in_room__`` edge, with a note, since walls are not graph nodes.

:func:`graph_to_text` goes the other way: sentences that this parser reads back into exactly
the given graph.

Anything else is an error: a word the grammar does not know, a relation without an object, an
ambiguous ``the``. The :class:`~pipeline.errors.InputError` quotes the words and lists what the
parser understands. It never drops an object or a relation silently.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable

from . import vocab
from ..errors import InputError
from .scene_graph import GraphObject, SceneGraph

LAMP = "<lamp>"  # placeholder class, resolved at the end (table_lamp or ceiling_lamp)

# --------------------------------------------------------------------------------- lexicon
# class -> synonyms (singular). Plurals are derived (see _plural) plus the irregulars below.
NOUNS: dict[str, tuple[str, ...]] = {
    "armchair": ("armchair", "arm chair", "easy chair", "recliner", "lounge chair"),
    "bookshelf": ("bookshelf", "book shelf", "bookcase", "book case"),
    "cabinet": ("cabinet", "cupboard", "chest of drawers", "drawer unit", "sideboard"),
    "ceiling_lamp": ("ceiling lamp", "ceiling light"),
    "chair": ("chair", "desk chair", "office chair", "dining chair"),
    "children_cabinet": ("children cabinet", "childrens cabinet", "kids cabinet", "toy cabinet"),
    "coffee_table": ("coffee table",),
    "desk": ("desk", "writing desk", "work desk", "computer desk"),
    "double_bed": ("double bed", "bed", "queen bed", "king bed", "queen size bed",
                   "king size bed"),
    "dressing_chair": ("dressing chair", "vanity chair"),
    "dressing_table": ("dressing table", "vanity table", "vanity", "dresser", "makeup table"),
    "kids_bed": ("kids bed", "kid bed", "childrens bed", "child bed", "bunk bed", "crib"),
    "nightstand": ("nightstand", "night stand", "bedside table", "night table",
                   "bedside cabinet"),
    "pendant_lamp": ("pendant lamp", "pendant light", "chandelier", "hanging lamp"),
    "shelf": ("shelf", "wall shelf", "shelving unit"),
    "single_bed": ("single bed", "twin bed"),
    "sofa": ("sofa", "couch", "settee", "loveseat"),
    "stool": ("stool", "footstool", "ottoman", "pouf"),
    "table": ("table", "dining table", "side table"),
    "tv_stand": ("tv stand", "television stand", "tv cabinet", "tv unit", "media console"),
    "wardrobe": ("wardrobe", "closet", "armoire"),
    "table_lamp": ("table lamp", "desk lamp", "bedside lamp", "reading lamp"),
    "television": ("television", "tv", "tv set", "telly"),
    "rug": ("rug", "carpet", "mat"),
    "plant": ("plant", "potted plant", "houseplant", "house plant", "pot plant"),
    LAMP: ("lamp", "light"),
}
_IRREGULAR_PLURALS = {"shelf": "shelves", "bookshelf": "bookshelves", "book shelf": "book shelves",
                      "wall shelf": "wall shelves", "couch": "couches", "tv": "tvs",
                      "chest of drawers": "chests of drawers", "pouf": "poufs"}

# Generic nouns refer back to any class of their family ("the bed" -> the single bed).
FAMILIES: dict[str, tuple[str, ...]] = {
    "bed": ("double_bed", "single_bed", "kids_bed"),
    "lamp": (LAMP, "table_lamp", "ceiling_lamp", "pendant_lamp"),
    "light": (LAMP, "table_lamp", "ceiling_lamp", "pendant_lamp"),
    "table": ("table", "coffee_table", "dressing_table"),
    "chair": ("chair", "armchair", "dressing_chair"),
    "cabinet": ("cabinet", "children_cabinet"),
    "shelf": ("shelf", "bookshelf"),
}

ATTRIBUTE_WORDS = {"tall": "tall", "high": "tall", "short": "short", "low": "short",
                   "large": "large", "big": "large", "huge": "large", "small": "small",
                   "little": "small", "tiny": "small"}

NUMBER_WORDS = {w: i + 1 for i, w in enumerate(
    "one two three four five six seven eight nine ten eleven twelve".split())}
NUMBER_WORDS.update({"a pair of": 2, "a couple of": 2, "pair of": 2})

_ORDINAL_WORDS = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth",
                  "ninth", "tenth", "eleventh", "twelfth")
ORDINALS = {w: i for i, w in enumerate(_ORDINAL_WORDS)}
ORDINALS.update({"last": -1, "other": "other"})

# determiners: kind "indef" | "def" | "each" (distributive over existing) | "all"
DETERMINERS = {"a": "indef", "an": "indef", "another": "indef", "some": "some",
               "the": "def", "this": "def", "that": "def", "these": "def", "those": "def",
               "each": "each", "every": "each", "each of the": "each", "each of these": "each",
               "both": "each", "both of the": "each", "both the": "each",
               "all": "each", "all the": "each", "all of the": "each"}

PRONOUNS = {"it": "it", "them": "them", "they": "them", "each of them": "each_them",
            "both of them": "each_them", "all of them": "each_them", "each one": "each_them"}


@dataclass(frozen=True)
class _Rel:
    """A relation phrase. kind: dir | touch | on | under | inside | surround | surrounded |
    eachside | room; side: left/right/behind/front/None; implied: the phrase names no object
    (``in front``, ``on its left``); its_: it refers back with "its"."""

    kind: str
    side: str | None = None
    implied: bool = False
    its: bool = False
    other: int = -1  # "between": the other end (object index); side "first"/"second"


def _directional() -> dict[str, _Rel]:
    out: dict[str, _Rel] = {}
    for side in ("left", "right"):
        for p in (f"{side} of", f"to the {side} of", f"on the {side} of", f"at the {side} of",
                  f"to {side} of"):
            out[p] = _Rel("dir", side)
        for p in (f"to the {side}", f"on the {side}", f"at the {side}"):
            out[p] = _Rel("dir", side, implied=True)
        for p in (f"to its {side}", f"on its {side}", f"at its {side}"):
            out[p] = _Rel("dir", side, implied=True, its=True)
        for pre in ("against", "touching", "next to", "beside", "on", "at", "flush against",
                    "up against"):
            out[f"{pre} the {side} side of"] = _Rel("touch", side)
            out[f"{pre} the {side} of"] = _Rel("touch", side) if pre != "on" and pre != "at" \
                else _Rel("dir", side)
            out[f"{pre} its {side} side"] = _Rel("touch", side, implied=True, its=True)
            out[f"{pre} the {side} side"] = _Rel("touch", side, implied=True)
    for p in ("behind", "in back of", "at the back of", "to the back of"):
        out[p] = _Rel("dir", "behind")
    for p in ("in front of", "to the front of", "at the front of"):
        out[p] = _Rel("dir", "front")
    out["in front"] = _Rel("dir", "front", implied=True)
    out["behind it"] = _Rel("dir", "behind", implied=True, its=True)
    for pre in ("against", "touching", "flush against", "up against", "next to"):
        out[f"{pre} the back of"] = _Rel("touch", "behind")
        out[f"{pre} the back side of"] = _Rel("touch", "behind")
        out[f"{pre} the front of"] = _Rel("touch", "front")
        out[f"{pre} the front side of"] = _Rel("touch", "front")
    for p in ("at the foot of", "at the end of"):
        out[p] = _Rel("touch", "front")
    for p, side in (("right behind", "behind"), ("right in front of", "front"),
                    ("directly behind", "behind"), ("directly in front of", "front"),
                    ("directly left of", "left"), ("directly right of", "right")):
        out[p] = _Rel("dir", side)
    for p in ("next to", "beside", "by", "alongside", "adjacent to", "touching", "against",
              "flush with", "flush against", "up against", "right next to", "right beside",
              "directly next to", "and touching"):
        out[p] = _Rel("touch", None)
    for p in ("on", "on top of", "upon", "onto", "atop", "on the top of"):
        out[p] = _Rel("on")
    out["on top"] = _Rel("on", implied=True)
    for p in ("under", "underneath", "beneath", "below", "under neath"):
        out[p] = _Rel("under")
    for p in ("in", "inside", "inside of", "within", "into"):
        out[p] = _Rel("inside")
    for p in ("tucked under", "pushed under", "tucked into", "pushed into"):
        out[p] = _Rel("inside")  # a chair tucked under a desk: its footprint inside the desk's
    out["around"] = _Rel("around")
    for p in ("surrounding", "surrounds", "surround", "encircling", "encircles",
              "encloses", "enclosing"):
        out[p] = _Rel("surround")
    for p in ("between", "in between"):
        out[p] = _Rel("between")
    for p in ("surrounded by", "encircled by", "enclosed by"):
        out[p] = _Rel("surrounded")
    for pre in ("on", "at", "to", "touching", "against", "next to", "beside", "by"):
        for each in ("each side", "either side", "both sides", "each of its sides",
                     "both its sides", "its sides", "its two sides", "each of the sides"):
            if each.startswith(("its", "each of its", "both its")):
                out[f"{pre} {each}"] = _Rel("eachside", None, implied=True, its=True)
                continue
            out[f"{pre} {each} of"] = _Rel("eachside", None)
            out[f"{pre} {each} of it"] = _Rel("eachside", None, implied=True, its=True)
            out[f"{pre} {each}"] = _Rel("eachside", None, implied=True)
    out["flanking"] = _Rel("eachside", None)
    return out


RELATIONS: dict[str, _Rel] = _directional()

ROOM_NOUNS = ("room", "bedroom", "space")
# Parts of the room shell that users name but the graph does not hold as nodes.
ROOM_PARTS = ("wall", "floor", "ground", "corner", "ceiling", "window", "door", "doorway")
ROOM_PHRASES = tuple(
    f"{pre} {det} {noun}"
    for pre, nouns in (("in", ("room", "bedroom", "corner")), ("against", ("wall",)),
                       ("along", ("wall",)), ("by", ("wall",)), ("on", ("floor", "ground")),
                       ("near", ("wall",)), ("at", ("wall",)))
    for det in ("the", "a", "this", "one")
    for noun in nouns
) + ("against the walls", "along the walls", "in the middle of the room",
     "in the centre of the room", "in the center of the room", "in it")

WITH_WORDS = ("with", "has", "have", "having", "holds", "holding", "carries", "carrying",
              "supports", "supporting", "contains", "containing", "features", "featuring",
              "includes", "including")
WHICH_WORDS = ("which", "that", "who", "where")
# Words that carry no information for the graph: copulas and placement verbs.
FILLER_WORDS = ("is", "are", "be", "was", "were", "there", "stands", "stand", "standing",
                "sits", "sit", "sitting", "lies", "lie", "lying", "rests", "rest", "resting",
                "placed", "place", "put", "located", "positioned", "set", "goes", "go",
                "also", "then", "furnished", "we", "i", "want", "need", "see", "can",
                "should", "please", "hangs", "hanging", "hung", "mounted", "pushed", "lined",
                "add", "directly", "just", "exactly", "here")
CONJUNCTIONS = ("and", ",", "plus", "as well as", "while", "whilst")
SENTENCE_ENDS = (".", ";", "!", "?", ":")


def _plural(word: str) -> str:
    if word in _IRREGULAR_PLURALS:
        return _IRREGULAR_PLURALS[word]
    head, _, last = word.rpartition(" ")
    if re.search(r"(s|sh|ch|x|z)$", last):
        last += "es"
    elif re.search(r"[^aeiou]y$", last):
        last = last[:-1] + "ies"
    else:
        last += "s"
    return f"{head} {last}".strip()


@dataclass(frozen=True)
class _Noun:
    cls: str
    family: tuple[str, ...]  # classes "the <noun>" may refer to
    plural: bool
    surface: str


def _build_lexicon() -> dict[tuple[str, ...], tuple[str, object]]:
    lex: dict[tuple[str, ...], tuple[str, object]] = {}

    def add(phrase: str, cat: str, payload) -> None:
        key = tuple(_tokens(phrase))
        if key not in lex:  # first wins: nouns and relations are added before fillers
            lex[key] = (cat, payload)

    for p in ROOM_PHRASES:
        add(p, "ROOMREL", p)
    for p, rel in RELATIONS.items():
        add(p, "REL", rel)
    for p, kind in PRONOUNS.items():
        add(p, "PRON", kind)
    for cls, words in NOUNS.items():
        for w in words:
            fam = FAMILIES.get(w, (cls,))
            add(w, "NOUN", _Noun(cls, fam, False, w))
            add(_plural(w), "NOUN", _Noun(cls, fam, True, _plural(w)))
    for w in ROOM_PARTS:
        add(w, "ROOMPART", w)
        add(_plural(w), "ROOMPART", w)
    for w in ROOM_NOUNS:
        add(w, "ROOM", w)
        add(_plural(w), "ROOM", w)
    for w, n in NUMBER_WORDS.items():
        add(w, "NUM", n)
    for w, a in ATTRIBUTE_WORDS.items():
        add(w, "ATTR", a)
    for w, k in ORDINALS.items():
        add(w, "ORD", k)
    for w, k in DETERMINERS.items():
        add(w, "DET", k)
    for w in WITH_WORDS:
        add(w, "WITH", w)
    for w in WHICH_WORDS:
        add(w, "WHICH", w)
    for w in CONJUNCTIONS:
        add(w, "AND", w)
    for w in FILLER_WORDS:
        add(w, "FILLER", w)
    return lex


def _tokens(text: str) -> list[str]:
    text = text.lower().replace("\u2019", "'").replace("'", "")
    text = re.sub(r"[-/_]", " ", text)
    return re.findall(r"[a-z]+|\d+|[.,;:!?]", text)


_LEXICON = _build_lexicon()
_MAX_PHRASE = max(len(k) for k in _LEXICON)


def describe_vocabulary() -> str:
    """One line naming what the parser understands (used in error messages)."""
    nouns = sorted({w for ws in NOUNS.values() for w in ws})
    rels = ("left of", "right of", "behind", "in front of", "against the left/right side of",
            "against the back/front of", "at the foot of", "next to/beside (... on the left)",
            "on each side of", "on", "under", "inside", "around/surrounding")
    return (f"objects: {', '.join(nouns)} (and plurals); attributes: "
            f"{', '.join(sorted(ATTRIBUTE_WORDS))}; counts: a, one..twelve, digits, a pair of; "
            f"references: the, each, both, all, first/second/last, it, them; relations: "
            f"{'; '.join(rels)}; also 'with'/'has', 'in the room', 'against the wall'")


# ----------------------------------------------------------------------------------- lexing
@dataclass
class _Item:
    cat: str           # NP | REL | ROOMREL | ROOM | WITH | WHICH | AND | END | ONE
    value: object
    text: str


@dataclass
class _NP:
    det: str | None          # indef | def | each | None
    count: int | None
    attribute: str
    noun: _Noun | None       # None for a pronoun or an elided "one"/"each"
    pronoun: str | None      # it | them | each_them | elided
    ordinal: int | None
    text: str


def _lex(sentence: list[str], raw: str) -> list[_Item]:
    items: list[_Item] = []
    unknown: list[str] = []
    i = 0
    while i < len(sentence):
        for n in range(min(_MAX_PHRASE, len(sentence) - i), 0, -1):
            key = tuple(sentence[i:i + n])
            if key in _LEXICON:
                cat, payload = _LEXICON[key]
                items.append(_Item(cat, payload, " ".join(key)))
                i += n
                break
        else:
            if sentence[i].isdigit() and 1 <= int(sentence[i]) <= 50:
                items.append(_Item("NUM", int(sentence[i]), sentence[i]))
            elif sentence[i].isdigit():
                raise InputError(f"text: the count {sentence[i]} in {raw!r} is out of range; "
                                 "use 1..50")
            else:
                unknown.append(sentence[i])
            i += 1
    if unknown:
        raise InputError(
            f"text: cannot place the word(s) {', '.join(repr(u) for u in dict.fromkeys(unknown))} "
            f"in {raw!r}; the parser understands {describe_vocabulary()}"
        )
    # Group determiners/counts/attributes/nouns into noun phrases.
    out: list[_Item] = []
    j = 0
    while j < len(items):
        it = items[j]
        if it.cat == "ROOMPART" or (it.cat == "DET" and j + 1 < len(items)
                                    and items[j + 1].cat == "ROOMPART"):
            part = items[j + 1].text if it.cat == "DET" else it.text
            raise InputError(
                f"text: {part!r} in {raw!r}: walls, floors, corners, windows and doors are not "
                "objects of the scene graph (every object is in the room already); relate "
                "objects to each other, e.g. 'a desk is left of the bed'"
            )
        if it.cat in ("DET", "NUM", "ATTR", "ORD", "NOUN", "PRON"):
            det = count = ordinal = None
            attribute = "none"
            words = []
            k = j
            if items[k].cat == "PRON":
                out.append(_Item("NP", _NP(None, None, "none", None, items[k].value, None,
                                           items[k].text), items[k].text))
                j = k + 1
                continue
            if items[k].cat == "DET":
                det = items[k].value
                words.append(items[k].text)
                k += 1
            if k < len(items) and items[k].cat == "NUM":
                count = items[k].value
                words.append(items[k].text)
                k += 1
            if k < len(items) and items[k].cat == "ORD":
                ordinal = items[k].value
                words.append(items[k].text)
                k += 1
            while k < len(items) and items[k].cat == "ATTR":
                if attribute != "none" and items[k].value != attribute:
                    raise InputError(
                        f"text: {' '.join(words + [items[k].text])!r} in {raw!r} has two "
                        f"attributes; an object takes one of {', '.join(vocab.ATTRIBUTES[1:])}"
                    )
                attribute = items[k].value
                words.append(items[k].text)
                k += 1
            if k < len(items) and items[k].cat == "NOUN":
                words.append(items[k].text)
                out.append(_Item("NP", _NP(det, count, attribute, items[k].value, None, ordinal,
                                           " ".join(words)), " ".join(words)))
                j = k + 1
                continue
            if k < len(items) and items[k].cat == "ROOM":
                words.append(items[k].text)
                out.append(_Item("ROOM", items[k].value, " ".join(words)))
                j = k + 1
                continue
            # No noun: an elided "one"/"each" ("two nightstands, one on each side").
            if attribute == "none" and ordinal is None and (
                    (det is None and count == 1) or (det == "each" and count is None)):
                out.append(_Item("NP", _NP(None, None, "none", None,
                                           "one" if count == 1 else "each_them", None,
                                           " ".join(words)), " ".join(words)))
                j = k
                continue
            raise InputError(
                f"text: {' '.join(words) or items[j].text!r} in {raw!r} is not followed by an "
                f"object name; the parser understands {describe_vocabulary()}"
            )
        if it.cat == "FILLER":
            j += 1
            continue
        out.append(it)
        j += 1
    return out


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
                if rel.kind == "between":
                    raise InputError(
                        f"text: 'between' in {raw!r} needs two objects ('between the bed and the "
                        "wardrobe', 'between them')"
                    )
                if rel.implied or rel.kind == "eachside" or cat == "END":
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
            if cat == "NP":
                np: _NP = it.value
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
                    if not with_mode:
                        head = subj
                        last_rel_index = None
            elif cat == "REL":
                if with_mode and prev_cat == "AND" and rel is None and head is not None and \
                        last_rel_index is not None:
                    # "a desk, which has a lamp on it, is behind the chair": back to the head
                    subj, with_mode, last_rel_index = head, False, None
                if subj is None:
                    raise InputError(
                        f"text: {it.text!r} in {raw!r} has no object before it to relate; start "
                        "with the object (e.g. 'a lamp is on the desk')"
                    )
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
                if subj is None:
                    raise InputError(f"text: {it.text!r} in {raw!r} has no object before it")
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
                head = last_obj if (last_obj is not None and last_rel_index is not None) \
                    else subj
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

    def _implied_target(self, rel: _Rel, head, with_mode, subj, raw, rel_text) -> _Group:
        if with_mode and head is not None:
            return _Group(list(head.ids), fresh=False, distributive=len(head.ids) > 1)
        if rel.its:
            subj = _split_for_it(subj)
            exclude = set(subj.ids)
            return self.resolve_pronoun(_NP(None, None, "none", None, "it", None, "its"), raw,
                                        head=None, exclude=exclude)
        raise InputError(
            f"text: {rel_text!r} in {raw!r} names no object; say what it relates to (e.g. "
            "'on each side of the bed')"
        )

    # ----------------------------------------------------------------------------- finish
    def finish(self) -> ParsedText:
        if not self.classes:
            raise InputError("text: no objects found; describe at least one object, e.g. 'a bed'")
        rels = self._merge()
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

    def _between_axis(self, a: int, b: int) -> tuple[str | None, str | None]:
        """Sides for "S between a and b": (S's side of a, S's side of b).

        From a relation stated between a and b: when a is in front of b, S is behind a and in
        front of b; when a is left of b, S is right of a and left of b; (None, None) if none.
        """
        for s, r, o in self.rels:
            if r.kind not in ("dir", "touch") or r.side is None or {s, o} != {a, b}:
                continue
            side = r.side if s == a else _OPPOSITE[r.side]  # where a stands relative to b
            return _OPPOSITE[side], side
        return None, None

    def _merge(self) -> list[tuple[int, str, int]]:
        """Turn the phrase relations into predicates (merging, then resolving sides)."""
        by_pair: dict[tuple[int, int], list[_Rel]] = {}
        order: list[tuple[int, int]] = []
        for s, r, o in self.rels:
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
                sideless = []
            for r in rs:
                if r.kind == "between":
                    first, second = (o, r.other) if r.side == "first" else (r.other, o)
                    lo_side, hi_side = self._between_axis(first, second)
                    if lo_side is None:
                        lo_side, hi_side = "right", "left"
                        if (s, first) not in axis_noted:
                            axis_noted.add((s, first))
                            self.notes.append(
                                f"'{self.name(s)}' is between '{self.name(first)}' and "
                                f"'{self.name(second)}', whose placement is not given: read "
                                "left to right")
                    r = _Rel("dir", lo_side if r.side == "first" else hi_side)
                if r.kind == "touch" and r.side is None:
                    k = used_sides.get(o, 0)
                    used_sides[o] = k + 1
                    side = ("left", "right")[k % 2]
                    self.notes.append(
                        f"'{self.name(s)}' touches '{self.name(o)}' with no side given: put on "
                        f"its {side} (say 'on the left'/'on the right' to choose)"
                    )
                    r = _Rel("touch", side)
                out.append(_to_triple(s, r, o))
        return out


_OPPOSITE = {"left": "right", "right": "left", "front": "behind", "behind": "front"}


def _split_for_it(subj: _Group | None) -> _Group | None:
    """In "a bed, a nightstand next to it", "it" cannot be part of the subject: the relation
    belongs to the last conjunct alone."""
    if subj is None or not subj.parts:
        return subj
    return _Group(list(subj.parts[-1]), fresh=subj.fresh, distributive=False, np=subj.np)


_DIR_PRED = {"left": "left of", "right": "right of", "behind": "behind", "front": "in front of"}
# A touching B from B's left: A's right side touches B (vocab.py's reading).
_TOUCH_PRED = {"left": "right touching", "right": "left touching", "behind": "front touching",
               "front": "behind touching"}


def _to_triple(s: int, r: _Rel, o: int) -> tuple[int, str, int]:
    if r.kind == "dir":
        return s, _DIR_PRED[r.side], o
    if r.kind == "touch":
        return s, _TOUCH_PRED[r.side], o
    if r.kind == "on":
        return s, "on", o
    if r.kind == "under":
        return o, "on", s
    if r.kind == "inside":
        return s, "inside", o
    if r.kind == "surround":
        return s, "surrounding", o
    if r.kind == "surrounded":
        return o, "surrounding", s
    raise AssertionError(r)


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
        parser.sentence(_lex(words, raw), raw)
    return parser.finish()


def text_to_graph(text: str) -> SceneGraph:
    """The scene graph of :func:`parse_text`."""
    return parse_text(text).graph


# ------------------------------------------------------------------------ graph -> English
_DESCRIBE = {"left of": "is to the left of", "right of": "is to the right of",
             "behind": "is behind", "in front of": "is in front of",
             "right touching": "is against the left side of",
             "left touching": "is against the right side of",
             "front touching": "is against the back of",
             "behind touching": "is against the front of",
             "inside": "is inside", "surrounding": "is surrounding", "on": "is on"}


_NUMBER_NAMES = tuple(w for w, n in sorted(NUMBER_WORDS.items(), key=lambda kv: kv[1])
                      if " " not in w)


def graph_to_text(graph: SceneGraph) -> str:
    """English sentences that :func:`parse_text` reads back into exactly ``graph``.

    One sentence lists the objects in order ("The room has a double bed, two nightstands and a
    tall wardrobe."), then one sentence per relation, naming objects "the <class>" or, when
    several share a noun, "the first/second/... <class>" by order.
    """
    nouns = [o.cls.replace("_", " ") for o in graph.objects]
    groups: list[list[int]] = []
    for i, o in enumerate(graph.objects):
        if groups and graph.objects[groups[-1][0]] == o:
            groups[-1].append(i)
        else:
            groups.append([i])
    parts = []
    for g in groups:
        o = graph.objects[g[0]]
        attr = "" if o.attribute == "none" else f"{o.attribute} "
        noun = nouns[g[0]]
        if len(g) == 1:
            article = "an" if (attr or noun)[0] in "aeiou" else "a"
            parts.append(f"{article} {attr}{noun}")
        else:
            count = _NUMBER_NAMES[len(g) - 1] if len(g) <= len(_NUMBER_NAMES) else str(len(g))
            parts.append(f"{count} {attr}{_plural(noun)}")
    listing = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
    sentences = [f"The room has {listing}."]

    def ref(i: int) -> str:
        family = FAMILIES.get(nouns[i], (graph.objects[i].cls,))
        same = [j for j, o in enumerate(graph.objects) if o.cls in family]
        if len(same) == 1:
            return f"the {nouns[i]}"
        k = same.index(i)
        if k >= len(_ORDINAL_WORDS):
            raise InputError(f"graph_to_text: more than {len(_ORDINAL_WORDS)} objects named "
                             f"{nouns[i]!r}; the text cannot tell them apart")
        return f"the {_ORDINAL_WORDS[k]} {nouns[i]}"

    for s, p, o in graph.relations:
        sentence = f"{ref(s)} {_DESCRIBE[p]} {ref(o)}."
        sentences.append(sentence[0].upper() + sentence[1:])
    return " ".join(sentences)
