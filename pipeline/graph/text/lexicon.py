"""The words the parser knows (classes, relations, numbers, attributes, room phrases) and
the lexer that turns a sentence into lexicon items."""
from __future__ import annotations

import re
from dataclasses import dataclass

from .. import vocab
from ...errors import InputError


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
    "double_bed": ("double bed", "bed") + tuple(
        f"{size}{kind} bed" for size in ("queen", "king", "full", "california king",
                                         "super king", "double")
        for kind in ("", " size", " sized")),
    "dressing_chair": ("dressing chair", "vanity chair"),
    "dressing_table": ("dressing table", "vanity table", "vanity", "dresser", "makeup table"),
    "kids_bed": ("kids bed", "kid bed", "childrens bed", "child bed", "bunk bed", "crib"),
    "nightstand": ("nightstand", "night stand", "bedside table", "night table",
                   "bedside cabinet"),
    "pendant_lamp": ("pendant lamp", "pendant light", "chandelier", "hanging lamp"),
    "shelf": ("shelf", "wall shelf", "shelving unit"),
    "single_bed": ("single bed",) + tuple(
        f"{size}{kind} bed" for size in ("twin", "single", "twin xl") for kind in ("", " size",
                                                                            " sized")),
    "sofa": ("sofa", "couch", "settee", "loveseat"),
    "stool": ("stool", "footstool", "ottoman", "pouf", "bench", "bed bench"),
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
                      "chest of drawers": "chests of drawers", "pouf": "poufs",
                      "bench": "benches", "bed bench": "bed benches"}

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
    for p in ("at its foot", "at its end", "at the foot of it", "at the end of it"):
        out[p] = _Rel("touch", "front", implied=True, its=True)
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
    for p in ("above", "over", "hanging above", "hanging over", "right above", "up above",
              "suspended above", "suspended over", "mounted above", "mounted over"):
        out[p] = _Rel("above")
    # facing / opposite: in front of (the camera convention, see predicates.py)
    for p in FACING_PHRASES:
        out[p] = _Rel("dir", "front")
    # reciprocal phrases relate the members of a group to each other, in order
    for p in ("face each other", "faces each other", "facing each other", "opposite each other",
              "face one another", "faces one another",
              "facing one another", "across from each other", "opposite one another"):
        out[p] = _Rel("pairwise", "front", implied=True)
    for p in ("side by side", "next to each other side by side"):
        out[p] = _Rel("pairwise", "left", implied=True)
    for p in ("next to each other", "beside each other", "against each other",
              "touching each other", "next to one another", "beside one another"):
        out[p] = _Rel("pairwise", "touch", implied=True)
    return out


FACING_PHRASES = ("facing", "faces", "face", "opposite", "opposite to", "opposite of",
                  "across from", "directly opposite", "directly across from", "looking at",
                  "looks at", "facing towards", "facing toward", "turned towards",
                  "turned toward")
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
# Sentence openers that carry nothing ("I'd like a bed" after contractions are expanded).
FILLER_PHRASES = tuple(f"{who} {verb}" for who in ("i", "we") for verb in (
    "would like", "would like to have", "want", "want to have", "need", "have", "have got",
    "would love", "got")) + ("there should be", "there will be", "let there be", "give me",
    "there has to be", "there must be")
# Filler words that are not verbs (a list without a verb before a relation: the relation is
# about the last item, see parser.py).
NON_VERB_FILLERS = ("also", "then", "directly", "just", "exactly", "here", "please", "there",
                    "we", "i")
FILLER_WORDS = ("is", "are", "be", "was", "were", "there", "stands", "stand", "standing",
                "sits", "sit", "sitting", "lies", "lie", "lying", "rests", "rest", "resting",
                "placed", "place", "put", "located", "positioned", "set", "goes", "go",
                "also", "then", "furnished", "we", "i", "want", "need", "see", "can",
                "should", "please", "hangs", "hanging", "hung", "mounted", "pushed", "lined",
                "add", "directly", "just", "exactly", "here", "will", "would", "should",
                "has to", "must", "kept", "keep", "fits", "fit", "sits right", "stood")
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
    for w in FILLER_WORDS + FILLER_PHRASES:
        add(w, "FILLER", w)
    return lex


_CONTRACTIONS = (
    (r"\bits?'s (?=(left|right|side|sides|front|back|foot|top|end)\b)", "its "),  # "it's left"
    (r"\b(there|it|that|here|what|where|this)'s\b", r"\1 is"),
    (r"\bid\b(?= (like|love|want)\b)", "i would"), (r"n't\b", " not"), (r"'re\b", " are"),
    (r"'ve\b", " have"), (r"'d\b", " would"), (r"\bi'm\b", "i am"), (r"'ll\b", " will"),
)


def _tokens(text: str) -> list[str]:
    text = text.lower().replace("\u2019", "'").replace("\u2018", "'")
    for pattern, repl in _CONTRACTIONS:
        text = re.sub(pattern, repl, text)
    text = re.sub(r"\b(my|our|your)\b", "the", text).replace("'", "")
    text = re.sub(r"[-/_]", " ", text)
    return re.findall(r"[a-z]+|\d+|[.,;:!?]", text)


_LEXICON = _build_lexicon()
_MAX_PHRASE = max(len(k) for k in _LEXICON)


def describe_vocabulary() -> str:
    """One line naming what the parser understands (used in error messages)."""
    nouns = sorted({w for ws in NOUNS.values() for w in ws})
    rels = ("left of", "right of", "behind", "in front of", "against the left/right side of",
            "against the back/front of", "at the foot of", "next to/beside (... on the left)",
            "on each side of", "on", "under", "above", "inside", "around/surrounding",
            "facing/opposite", "side by side", "face each other")
    return (f"objects: {', '.join(nouns)} (and plurals); attributes: "
            f"{', '.join(sorted(ATTRIBUTE_WORDS))}; counts: a, one..twelve, digits, a pair of; "
            f"references: the, each, both, all, first/second/last, it, them; relations: "
            f"{'; '.join(rels)}; also 'with'/'has', 'in the room', 'against the wall' (other "
            "walls, corners, windows and doors are dropped with a note)")


# ----------------------------------------------------------------------------------- lexing
@dataclass
class _Item:
    cat: str           # NP | REL | ROOMREL | ROOM | WITH | WHICH | AND | END | ONE
    value: object
    text: str
    verb: bool = False  # a verb (is, are, stands, ...) came right before it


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
    verb = False
    for it in items:  # mark what follows a verb ("a bed and a desk are left of ...")
        if it.cat == "FILLER":
            verb = verb or it.text not in NON_VERB_FILLERS
        else:
            it.verb, verb = verb, False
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
