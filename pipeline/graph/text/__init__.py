"""Plain English room descriptions -> scene graphs, by rules (no learned model, no downloads).

    >>> parse_text("A double bed with a nightstand on each side. A lamp is on each nightstand.")

gives a double bed, two nightstands (one touching each side of the bed) and two table lamps
(one on each nightstand). The parser reads a small, fixed grammar:

* **Objects** are noun phrases ``[determiner|count] [attribute] noun``: ``a``, ``an``, ``the``,
  ``one`` .. ``twelve`` or digits, ``a pair of``, ``each``/``every``/``both``/``all``; attributes
  ``tall`` (``high``), ``short`` (``low``), ``large`` (``big``, ``huge``), ``small`` (``little``,
  ``tiny``); nouns and their synonyms and plurals from :data:`NOUNS` (``night stand`` /
  ``bedside table`` -> nightstand, ``closet`` -> wardrobe, ``TV`` -> television, ``carpet`` ->
  rug, ``bed`` and ``queen/king/full bed`` -> double_bed, ``twin bed`` -> single_bed, ...).
  Contractions are expanded first (``there's``, ``it's``, ``I'd like``).
* **Reference**: ``the bed`` names the bed already mentioned (any bed class) or, when none was,
  introduces one; ``the first/second/last nightstand`` pick by order of mention; ``each
  nightstand``, ``both nightstands``, ``the nightstands`` name all of them; ``the other
  nightstand`` the one not named most recently; ``a second lamp`` is one more lamp; ``it`` is the head
  of a ``with``/``has`` clause inside one, else the most recently mentioned single object other
  than the clause's subject; ``them``/``they``/``each of them`` the most recent group.
* **Relations** (subject A, object B), every predicate of :data:`pipeline.graph.vocab.PREDICATES`:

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
  A is under / beneath / below B                (B, on, A); a rug under a bed: (A, behind
                                                touching, B); a seat under a table: (A,
                                                inside, B) (see :mod:`.predicates`)
  A is above / over B                           (A, on, B) on a support; else (A, inside, B)
                                                or, for a shelf or TV, (A, behind, B)
  A is facing / opposite / across from B        (A, in front of, B) (camera convention)
  A and B face each other; two A side by side   (A1, in front of, A2); (A1, left of, A2)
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
  read as the implicit ``__in_room__`` edge, with a note, since walls are not graph nodes. Other
  phrases about walls, corners, windows, doors, the ceiling or decor (``by the window``, ``a
  mirror above``) are dropped with a note, keeping the rest (:mod:`.roomparts`).
* After a list with no verb, a relation belongs to the last item (``a bed, two nightstands and
  a closet to the left of the bed``); a leading relation belongs to the object named after it
  (``next to the bed there's a nightstand``).

:func:`graph_to_text` goes the other way: sentences that this parser reads back into exactly
the given graph.

Anything else is an error: a word the grammar does not know, a relation without an object, an
ambiguous ``the``. The :class:`~pipeline.errors.InputError` quotes the words and lists what the
parser understands. It never drops an object or a relation silently: every dropped room-part
phrase is a note.
"""
from __future__ import annotations

from .describe import graph_to_text
from .lexicon import NOUNS, describe_vocabulary
from .parser import ParsedText, parse_text, text_to_graph

__all__ = ["NOUNS", "ParsedText", "describe_vocabulary", "graph_to_text", "parse_text",
           "text_to_graph"]
