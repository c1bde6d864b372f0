"""Scene graph -> English sentences that :func:`~.parser.parse_text` reads back into it."""
from __future__ import annotations

from ...errors import InputError
from ..scene_graph import SceneGraph
from .lexicon import FAMILIES, NUMBER_WORDS, _ORDINAL_WORDS, _plural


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
