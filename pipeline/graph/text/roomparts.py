"""Phrases about the room shell and wall decor, which the scene graph cannot hold.

Walls, corners, windows, doors, the ceiling and the floor are not graph nodes, and mirrors,
paintings or curtains are not classes of :mod:`pipeline.graph.vocab`. Before a sentence is
lexed, :func:`strip_room_parts` drops each phrase that places something relative to one
("by the window", "along the left wall", "facing the door", "a mirror above it") and keeps the
rest of the sentence; every dropped phrase becomes a note. The room phrases the lexicon reads
as the implicit in-room edge ("against the wall", "in the corner") are kept as they are.
"""
from __future__ import annotations

from .lexicon import FACING_PHRASES, RELATIONS, ROOM_PHRASES, _LEXICON, _tokens

PARTS = ("wall", "walls", "corner", "corners", "window", "windows", "door", "doors", "doorway",
         "doorways", "ceiling", "floor", "ground", "windowsill", "window sill", "entrance",
         "entry", "closet door", "balcony", "fireplace", "radiator", "heater")
DECOR = ("mirror", "mirrors", "painting", "paintings", "picture", "pictures", "poster",
         "posters", "artwork", "art", "curtain", "curtains", "blind", "blinds", "clock",
         "photo", "photos", "photograph", "photographs", "frame", "frames")
# words between the determiner and the part: "the far left wall", "the big bay window"
_MODIFIERS = {"far", "back", "rear", "left", "right", "front", "side", "opposite", "other",
              "big", "large", "small", "tall", "wide", "bay", "french", "main", "entrance",
              "bedroom", "room", "north", "south", "east", "west", "long", "short", "same",
              "sliding", "glass", "framed", "full", "length", "round", "wall", "huge",
              "little", "single", "double", "closet", "bathroom", "first", "second", "only"}
_DETERMINERS = {"the", "a", "an", "this", "that", "one", "each", "both", "two", "its", "every"}
_PREPOSITIONS = {tuple(_tokens(p)) for p in RELATIONS} | {tuple(_tokens(p)) for p in (
    "near", "near to", "close to", "nearby", "toward", "towards", "along", "looking out",
    "looking out of", "overlooking", "overlooks", "away from", "far from", "from", "at",
    "by", "under", "underneath", "below", "beneath", "above", "over", "in", "into", "to",
    "on", "across", "across from", "opposite", "next to", "against", "beside", "between",
    "in between", "out of", "up to", "with its back to", "with its head against",
    "with its headboard against") + FACING_PHRASES}
_MAX_PREP = max(len(p) for p in _PREPOSITIONS)
_ROOM_PHRASES = {tuple(_tokens(p)) for p in ROOM_PHRASES}
_CONJ = {"and", ",", "plus"}
_PARTS = {tuple(_tokens(p)) for p in PARTS}
_DECOR = {tuple(_tokens(p)) for p in DECOR}


def _noun_at(words: list[str], k: int) -> int:
    """Length of a room part / decor noun starting at ``words[k]`` (0: none). A part word
    that begins a furniture name ("wall shelf", "ceiling lamp") is not a part."""
    for n in (3, 2):
        if tuple(words[k:k + n]) in _LEXICON and _LEXICON[tuple(words[k:k + n])][0] == "NOUN":
            return 0
    for n in (2, 1):
        if tuple(words[k:k + n]) in _PARTS | _DECOR:
            return n
    return 0


def strip_room_parts(words: list[str]) -> tuple[list[str], list[str]]:
    """Drop the phrases about room parts and decor; returns (remaining words, notes)."""
    notes: list[str] = []
    k = 0
    while k < len(words):
        n = _noun_at(words, k)
        if not n:
            k += 1
            continue
        end = k + n
        if words[end:end + 3] in (["of", "the", "room"], ["of", "the", "bedroom"]):
            end += 3
        start = k
        while start > 0 and words[start - 1] in _MODIFIERS:
            start -= 1
        if start > 0 and words[start - 1] in _DETERMINERS:
            start -= 1
        prep = next((m for m in range(min(_MAX_PREP, start), 0, -1)
                     if tuple(words[start - m:start]) in _PREPOSITIONS), 0)
        if prep and tuple(words[start - prep:k + n]) in _ROOM_PHRASES:
            del words[k + n:end]  # "in the corner (of the room)": the lexicon's room phrase
            k = k + n
            continue
        noun = " ".join(words[k:k + n])
        if prep:
            start -= prep
            what = "room parts are not objects of the scene graph" if tuple(
                words[k:k + n]) in _PARTS else f"{noun!r} is not an object class of the graph"
        else:
            # the part is itself a subject or a list item: drop it with the relation phrase
            # after it ("a painting above | the bed"), else with the rest of its clause
            after = end
            while after < len(words) and _LEXICON.get((words[after],), ("",))[0] == "FILLER":
                after += 1
            rel = next((m for m in range(min(_MAX_PREP, len(words) - after), 0, -1)
                        if tuple(words[after:after + m]) in _PREPOSITIONS), 0)
            if rel:
                end = after + rel
            else:
                while end < len(words) and words[end] not in _CONJ:
                    end += 1
            what = (f"{noun!r} is not an object class of the graph" if tuple(words[k:k + n])
                    in _DECOR else "room parts are not objects of the scene graph")
        phrase = " ".join(words[start:end])
        notes.append(f"{phrase!r}: dropped ({what}); the rest of the sentence is kept")
        del words[start:end]
        # no dangling "and" / "," where the phrase was
        while start < len(words) and words[start] in _CONJ and (
                start == 0 or words[start - 1] in _CONJ or start + 1 == len(words)):
            del words[start]
        while start > 0 and words[start - 1] in _CONJ and (start == len(words)
                                                           or words[start] in _CONJ):
            del words[start - 1]
            start -= 1
        k = start
    return words, notes
