"""The rule-based sentence parser: every predicate, plurals, synonyms, references, errors."""
from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.graph import vocab
from pipeline.errors import InputError
from pipeline.graph.text import NOUNS, graph_to_text, parse_text, text_to_graph


def triples(text: str) -> set[tuple[str, str, str]]:
    """Relations as (subject name, predicate, object name), names like 'nightstand#1'."""
    parsed = parse_text(text)
    return {(parsed.names[s], p, parsed.names[o]) for s, p, o in parsed.graph.relations}


def classes(text: str) -> list[str]:
    return [o.cls for o in text_to_graph(text).objects]


# ----------------------------------------------------------------------------- the example
def test_brief_example():
    text = ("A double bed with a nightstand on each side. A lamp is on each nightstand. "
            "A wardrobe is to the left of the bed. A tall bookshelf stands behind the desk.")
    parsed = parse_text(text)
    assert [o.cls for o in parsed.graph.objects] == [
        "double_bed", "nightstand", "nightstand", "table_lamp", "table_lamp", "wardrobe",
        "bookshelf", "desk"]
    assert parsed.graph.objects[6].attribute == "tall"
    assert triples(text) == {
        ("nightstand#1", "right touching", "double_bed#1"),
        ("nightstand#2", "left touching", "double_bed#1"),
        ("table_lamp#1", "on", "nightstand#1"),
        ("table_lamp#2", "on", "nightstand#2"),
        ("wardrobe#1", "left of", "double_bed#1"),
        ("bookshelf#1", "behind", "desk#1"),
    }


# ----------------------------------------------------------------------- every predicate
@pytest.mark.parametrize("phrase, predicate, reverse", [
    ("is to the left of", "left of", False),
    ("is left of", "left of", False),
    ("is on the left of", "left of", False),
    ("is to the right of", "right of", False),
    ("is right of", "right of", False),
    ("is behind", "behind", False),
    ("is in back of", "behind", False),
    ("is in front of", "in front of", False),
    ("is against the left side of", "right touching", False),
    ("is on the left side of", "right touching", False),
    ("is to the left of and touching", "right touching", False),
    ("is against the right side of", "left touching", False),
    ("stands touching the right side of", "left touching", False),
    ("is against the back of", "front touching", False),
    ("is against the front of", "behind touching", False),
    ("is at the foot of", "behind touching", False),
    ("is inside", "inside", False),
    ("is in", "inside", False),
    ("is within", "inside", False),
    ("is surrounding", "surrounding", False),
    ("is around", "surrounding", False),
    ("surrounds", "surrounding", False),
    ("is surrounded by", "surrounding", True),
    ("is on", "on", False),
    ("sits on top of", "on", False),
    ("is under", "on", True),
    ("is beneath", "on", True),
    ("lies underneath", "on", True),
])
def test_every_predicate(phrase, predicate, reverse):
    got = triples(f"A rug {phrase} the desk.")
    want = ("desk#1", predicate, "rug#1") if reverse else ("rug#1", predicate, "desk#1")
    assert got == {want}


def test_all_predicates_are_reachable():
    text = ("A chair is left of the desk. A stool is right of the desk. A sofa is behind the "
            "desk. A table is in front of the desk. A cabinet is against the left side of the "
            "desk. A shelf is against the right side of the desk. A wardrobe is against the back "
            "of the desk. An armchair is against the front of the desk. A plant is inside the "
            "rug. A rug surrounds the bed. A lamp is on the desk.")
    got = {p for _, p, _ in triples(text)}
    assert got == set(vocab.PREDICATES[1:])


@pytest.mark.parametrize("text, side", [
    ("A chair is next to the bed on the left.", "right touching"),
    ("A chair is beside the bed on the right.", "left touching"),
    ("A chair is next to the bed on its left side.", "right touching"),
    ("A chair is in front of the bed, touching it.", "behind touching"),
    ("A chair is behind the bed and touching it.", "front touching"),
])
def test_touching_sides(text, side):
    assert triples(text) == {("chair#1", side, "double_bed#1")}


def test_between_and_around():
    assert triples("A nightstand is between the bed and the wardrobe.") == {
        ("nightstand#1", "right of", "double_bed#1"), ("nightstand#1", "left of", "wardrobe#1")}
    assert triples("Two single beds with a nightstand between them.") == {
        ("nightstand#1", "right of", "single_bed#1"), ("nightstand#1", "left of", "single_bed#2")}
    assert triples("A sofa is in front of the TV stand. A coffee table is between the sofa and "
                   "the TV stand.") >= {("coffee_table#1", "behind", "sofa#1"),
                                        ("coffee_table#1", "in front of", "tv_stand#1")}
    assert triples("Four chairs around the table.") == {
        ("chair#1", "right touching", "table#1"), ("chair#2", "left touching", "table#1"),
        ("chair#3", "behind touching", "table#1"), ("chair#4", "front touching", "table#1")}
    assert triples("A rug around the bed.") == {("rug#1", "surrounding", "double_bed#1")}
    assert triples("A chair is tucked under the desk.") == {("chair#1", "inside", "desk#1")}


def test_sideless_touching_takes_sides_in_turn_and_says_so():
    parsed = parse_text("Two chairs are next to the desk.")
    names = parsed.names
    got = {(names[s], p, names[o]) for s, p, o in parsed.graph.relations}
    assert got == {("chair#1", "right touching", "desk#1"), ("chair#2", "left touching", "desk#1")}
    assert sum("no side given" in n for n in parsed.notes) == 2


# --------------------------------------------------------------------- counts and plurals
def test_counts_and_plurals():
    assert classes("Two chairs, three stools and a pair of nightstands.") == (
        ["chair"] * 2 + ["stool"] * 3 + ["nightstand"] * 2)
    assert classes("4 bookshelves and 2 shelves.") == ["bookshelf"] * 4 + ["shelf"] * 2
    assert classes("Two bedside tables.") == ["nightstand"] * 2


def test_each_side_copies_one_per_side():
    for text in ("A bed with a nightstand on each side.",
                 "A nightstand is on either side of the bed.",
                 "Two nightstands, one on each side of the bed.",
                 "A bed. Nightstands are on both sides of it."):
        got = triples(text)
        assert got == {("nightstand#1", "right touching", "double_bed#1"),
                       ("nightstand#2", "left touching", "double_bed#1")}, text


def test_each_object_copies_the_subject():
    text = "Three desks. A chair is in front of each desk."
    assert classes(text) == ["desk"] * 3 + ["chair"] * 3
    assert triples(text) == {(f"chair#{k}", "in front of", f"desk#{k}") for k in (1, 2, 3)}
    text = "Two nightstands. Each nightstand has a lamp on it."
    assert triples(text) == {(f"table_lamp#{k}", "on", f"nightstand#{k}") for k in (1, 2)}
    text = "Two nightstands. Two lamps, one on each nightstand."
    assert triples(text) == {(f"table_lamp#{k}", "on", f"nightstand#{k}") for k in (1, 2)}


def test_plural_subject_relates_each_member():
    text = "Two chairs are in front of the desk."
    assert triples(text) == {("chair#1", "in front of", "desk#1"),
                             ("chair#2", "in front of", "desk#1")}


# ------------------------------------------------------------------------------- synonyms
@pytest.mark.parametrize("word, cls", [
    ("night stand", "nightstand"), ("bedside table", "nightstand"), ("nightstand", "nightstand"),
    ("closet", "wardrobe"), ("armoire", "wardrobe"), ("TV", "television"),
    ("television", "television"), ("carpet", "rug"), ("bed", "double_bed"),
    ("single bed", "single_bed"), ("kid's bed", "kids_bed"), ("couch", "sofa"),
    ("bookcase", "bookshelf"), ("TV stand", "tv_stand"), ("coffee table", "coffee_table"),
    ("desk lamp", "table_lamp"), ("chandelier", "pendant_lamp"), ("ceiling light", "ceiling_lamp"),
    ("dresser", "dressing_table"), ("potted plant", "plant"), ("arm-chair", "armchair"),
])
def test_synonyms(word, cls):
    assert classes(f"A {word} is in the room.") == [cls]


def test_every_class_has_a_name():
    names = {c for c in NOUNS}
    assert set(vocab.OBJECT_CLASSES[1:]) <= names


def test_lamp_depends_on_support():
    parsed = parse_text("A lamp is on the desk. A lamp.")
    assert [o.cls for o in parsed.graph.objects] == ["table_lamp", "desk", "ceiling_lamp"]
    assert len([n for n in parsed.notes if "read as" in n]) == 2


@pytest.mark.parametrize("word, attribute", [
    ("tall", "tall"), ("high", "tall"), ("short", "short"), ("low", "short"),
    ("large", "large"), ("big", "large"), ("small", "small"), ("little", "small"),
])
def test_attributes(word, attribute):
    graph = text_to_graph(f"A {word} wardrobe.")
    assert graph.objects[0].attribute == attribute


# ---------------------------------------------------------------------------- references
def test_coreference():
    text = "A desk with a chair in front of it and a lamp on it. The chair is left of the bed."
    assert triples(text) == {("chair#1", "in front of", "desk#1"),
                             ("table_lamp#1", "on", "desk#1"),
                             ("chair#1", "left of", "double_bed#1")}
    # "the bed" refers to a single bed mentioned before (family match)
    assert classes("A single bed. A rug is under the bed.") == ["single_bed", "rug"]
    # "it" across sentences, and "the first/second"
    text = "There is a wardrobe. A plant is next to it on the right."
    assert triples(text) == {("plant#1", "left touching", "wardrobe#1")}
    text = "Two nightstands. A lamp is on the second nightstand."
    assert triples(text) == {("table_lamp#1", "on", "nightstand#2")}
    text = "Two nightstands. A lamp is on the first nightstand. A plant is on the other nightstand."
    assert triples(text) == {("table_lamp#1", "on", "nightstand#1"),
                             ("plant#1", "on", "nightstand#2")}
    assert classes("A lamp is on the desk. A second lamp is on the desk.") == [
        "table_lamp", "desk", "table_lamp"]
    text = "A bed, a night stand touching each side of it, a lamp on each night stand."
    assert len(triples(text)) == 4


def test_relative_clause_and_room_phrases():
    parsed = parse_text("A desk, which has a lamp on it, is behind the chair. "
                        "A bed is against the wall.")
    got = {(parsed.names[s], p, parsed.names[o]) for s, p, o in parsed.graph.relations}
    assert got == {("table_lamp#1", "on", "desk#1"), ("desk#1", "behind", "chair#1")}
    assert any("against the wall" in n for n in parsed.notes)
    assert classes("The bedroom has a bed and two chairs.") == ["double_bed", "chair", "chair"]


# ---------------------------------------------------------------------------------- errors
@pytest.mark.parametrize("text, fragment", [
    ("A purple sofa.", "'purple'"),
    ("", "empty"),
    ("   .  ", "no objects"),
    ("On the desk.", "no object before it"),
    ("A lamp is on.", "names no object"),
    ("A lamp is on the desk and behind.", "'behind' in"),
    ("A lamp is behind, the desk.", "not followed by an object"),
    ("Two lamps. The lamp is on the desk.", "ambiguous"),
    ("A lamp is on each nightstand.", "none was mentioned"),
    ("A tall small wardrobe.", "two attributes"),
    ("A lamp is on the two.", "not followed by an object name"),
    ("Two nightstands. A lamp is on the third nightstand.", "only 2"),
    ("A lamp is on it.", "does not refer"),
    ("Lamps are on the desk.", "no count"),
    ("Some chairs are in front of the desk.", "no count"),
    ("A lamp is on the right nightstand.", "'on the right' in"),
    ("Three nightstands, one on each side of the bed.", "each side"),
    ("A bed a desk.", "two object names in a row"),
    ("The desk is on the desk.", "itself"),
    ("A lamp is between the bed.", "needs two objects"),
    ("A sofa faces each other.", "needs two or more objects"),
    ("Curtains cover the window.", "no objects found"),
    ("On the desk.", "no object before it"),
    ("A lamp is in between.", "needs two objects"),
    ("Three chairs. A lamp is between the chairs.", "needs two objects"),
])
def test_errors(text, fragment):
    with pytest.raises(InputError) as info:
        parse_text(text)
    assert fragment in str(info.value)


def test_unknown_words_error_lists_the_vocabulary():
    with pytest.raises(InputError) as info:
        parse_text("A shiny bed near a sofa.")
    msg = str(info.value)
    assert "'shiny'" in msg and "'near'" in msg
    assert "nightstand" in msg and "left of" in msg and "\n" not in msg


def test_never_drops_objects():
    text = "A bed, a desk, a chair, a wardrobe and a sofa."
    assert len(text_to_graph(text).objects) == 5


# ---------------------------------------------------------------------- graph -> text -> graph
def test_graph_to_text_round_trips_room_graphs():
    import numpy as np

    from pipeline.data.procedural import generate_room
    from pipeline.data.relations import full_scene_graph, sample_training_graph

    for seed in range(8):
        layout = generate_room(seed)
        for graph in (full_scene_graph(layout),
                      sample_training_graph(layout, np.random.default_rng(seed))):
            parsed = parse_text(graph_to_text(graph))
            assert parsed.graph == graph, seed
            assert parsed.notes == ()


def test_graph_to_text_every_predicate_and_attribute():
    from pipeline.graph.scene_graph import GraphObject, SceneGraph

    objects = [GraphObject("table"), GraphObject("coffee_table", "small"), GraphObject("table"),
               GraphObject("table_lamp", "tall"), GraphObject("rug", "large")]
    for p in vocab.PREDICATES[1:]:
        graph = SceneGraph(tuple(objects), ((0, p, 2), (1, p, 4)))
        text = graph_to_text(graph)
        assert parse_text(text).graph == graph, text
    assert graph_to_text(SceneGraph((GraphObject("armchair"),))) == "The room has an armchair."


# ------------------------------------------------ everyday descriptions (issue 15)
FRESH = Path(__file__).parent / "fixtures" / "bedroom_descriptions.txt"


def test_fresh_everyday_descriptions_all_parse():
    """The fresh set written before the parser learnt them (7 of 24 parsed then)."""
    lines = [x.strip() for x in FRESH.read_text().splitlines()
             if x.strip() and not x.startswith("#")]
    assert len(lines) == 24
    for line in lines:
        parsed = parse_text(line)
        assert parsed.graph.objects, line


# (text, classes in order of mention, relations as (name, predicate, name))
EVERYDAY = [
    ('A bed and a desk are to the left of the wardrobe.',
     ['double_bed', 'desk', 'wardrobe'],
     {('desk#1', 'left of', 'wardrobe#1'), ('double_bed#1', 'left of', 'wardrobe#1')}),
    ('A bed, a desk and a wardrobe to the left of the desk.',
     ['double_bed', 'desk', 'wardrobe'],
     {('wardrobe#1', 'left of', 'desk#1')}),
    ('A desk, a chair and a lamp on the desk.',
     ['desk', 'chair', 'table_lamp'],
     {('table_lamp#1', 'on', 'desk#1')}),
    ('A bed, two nightstands, a wardrobe and a rug under the bed.',
     ['double_bed', 'nightstand', 'nightstand', 'wardrobe', 'rug'],
     {('rug#1', 'behind touching', 'double_bed#1')}),
    ('A king-size bed with a nightstand on either side.',
     ['double_bed', 'nightstand', 'nightstand'],
     {('nightstand#2', 'left touching', 'double_bed#1'), ('nightstand#1', 'right touching', 'double_bed#1')}),
    ('A queen sized bed and a twin bed.',
     ['double_bed', 'single_bed'],
     set()),
    ('Two single beds. A nightstand is between them.',
     ['single_bed', 'single_bed', 'nightstand'],
     {('nightstand#1', 'right of', 'single_bed#1'), ('nightstand#1', 'left of', 'single_bed#2')}),
    ('A full size bed against the wall.',
     ['double_bed'],
     set()),
    ('A California king bed with two bedside tables.',
     ['double_bed', 'nightstand', 'nightstand'],
     set()),
    ('A twin-size bed next to a desk on the left.',
     ['single_bed', 'desk'],
     {('single_bed#1', 'right touching', 'desk#1')}),
    ("There's a desk and a chair.",
     ['desk', 'chair'],
     set()),
    ("There're two nightstands next to the bed.",
     ['nightstand', 'nightstand', 'double_bed'],
     {('nightstand#2', 'left touching', 'double_bed#1'), ('nightstand#1', 'right touching', 'double_bed#1')}),
    ("It's a bed with a lamp on its left.",
     ['double_bed', 'ceiling_lamp'],
     {('ceiling_lamp#1', 'left of', 'double_bed#1')}),
    ("I've got a wardrobe and a desk.",
     ['wardrobe', 'desk'],
     set()),
    ("We'd like a sofa facing the TV.",
     ['sofa', 'television'],
     {('sofa#1', 'in front of', 'television#1')}),
    ("A bed with a nightstand on it's left.",
     ['double_bed', 'nightstand'],
     {('nightstand#1', 'left of', 'double_bed#1')}),
    ('The sofa faces the TV stand.',
     ['sofa', 'tv_stand'],
     {('sofa#1', 'in front of', 'tv_stand#1')}),
    ('The armchair is facing the bed.',
     ['armchair', 'double_bed'],
     {('armchair#1', 'in front of', 'double_bed#1')}),
    ('A desk across from the bed.',
     ['desk', 'double_bed'],
     {('desk#1', 'in front of', 'double_bed#1')}),
    ('Two armchairs facing each other.',
     ['armchair', 'armchair'],
     {('armchair#1', 'in front of', 'armchair#2')}),
    ('A sofa and an armchair are opposite each other.',
     ['sofa', 'armchair'],
     {('sofa#1', 'in front of', 'armchair#1')}),
    ('Two nightstands side by side.',
     ['nightstand', 'nightstand'],
     {('nightstand#1', 'left of', 'nightstand#2')}),
    ('Two wardrobes next to each other.',
     ['wardrobe', 'wardrobe'],
     {('wardrobe#1', 'right touching', 'wardrobe#2')}),
    ('A pendant lamp above the bed.',
     ['pendant_lamp', 'double_bed'],
     {('pendant_lamp#1', 'inside', 'double_bed#1')}),
    ('A lamp above the desk.',
     ['table_lamp', 'desk'],
     {('table_lamp#1', 'on', 'desk#1')}),
    ('A lamp hangs over the bed.',
     ['ceiling_lamp', 'double_bed'],
     {('ceiling_lamp#1', 'inside', 'double_bed#1')}),
    ('A bookshelf above the bed.',
     ['bookshelf', 'double_bed'],
     {('bookshelf#1', 'behind', 'double_bed#1')}),
    ('A TV above the dresser.',
     ['television', 'dressing_table'],
     {('television#1', 'on', 'dressing_table#1')}),
    ('A shelf is mounted above the sofa.',
     ['shelf', 'sofa'],
     {('shelf#1', 'behind', 'sofa#1')}),
    ('A rug under the bed.',
     ['rug', 'double_bed'],
     {('rug#1', 'behind touching', 'double_bed#1')}),
    ('A rug underneath the coffee table.',
     ['rug', 'coffee_table'],
     {('coffee_table#1', 'on', 'rug#1')}),
    ('A chair under the desk.',
     ['chair', 'desk'],
     {('chair#1', 'inside', 'desk#1')}),
    ('A stool is below the dressing table.',
     ['stool', 'dressing_table'],
     {('stool#1', 'inside', 'dressing_table#1')}),
    ('A cabinet under the TV.',
     ['cabinet', 'television'],
     {('television#1', 'on', 'cabinet#1')}),
    ('A bed. Two nightstands, one on each side.',
     ['double_bed', 'nightstand', 'nightstand'],
     {('nightstand#2', 'left touching', 'double_bed#1'), ('nightstand#1', 'right touching', 'double_bed#1')}),
    ('A bed with nightstands, one on each side.',
     ['double_bed', 'nightstand', 'nightstand'],
     {('nightstand#2', 'left touching', 'double_bed#1'), ('nightstand#1', 'right touching', 'double_bed#1')}),
    ('A bed and a desk. A chair is between them.',
     ['double_bed', 'desk', 'chair'],
     {('chair#1', 'left of', 'desk#1'), ('chair#1', 'right of', 'double_bed#1')}),
    ('A bed, a nightstand and a lamp on the nightstand.',
     ['double_bed', 'nightstand', 'table_lamp'],
     {('table_lamp#1', 'on', 'nightstand#1')}),
    ('A bed. It has a rug under it.',
     ['double_bed', 'rug'],
     {('rug#1', 'behind touching', 'double_bed#1')}),
    ('A bed with two nightstands. Lamps are on them.',
     ['double_bed', 'nightstand', 'nightstand', 'table_lamp', 'table_lamp'],
     {('table_lamp#2', 'on', 'nightstand#2'), ('table_lamp#1', 'on', 'nightstand#1')}),
    ('A bed with two nightstands. The nightstands have lamps on them.',
     ['double_bed', 'nightstand', 'nightstand', 'table_lamp', 'table_lamp'],
     {('table_lamp#2', 'on', 'nightstand#2'), ('table_lamp#1', 'on', 'nightstand#1')}),
    ('A desk with a chair. The chair is in front of the desk.',
     ['desk', 'chair'],
     {('chair#1', 'in front of', 'desk#1')}),
    ('The bed is next to the window.',
     ['double_bed'],
     set()),
    ('A desk is in front of the window.',
     ['desk'],
     set()),
    ('A wardrobe is between the door and the bed.',
     ['wardrobe', 'double_bed'],
     set()),
    ('A bed is along the far wall with a nightstand on each side.',
     ['double_bed', 'nightstand', 'nightstand'],
     {('nightstand#2', 'left touching', 'double_bed#1'), ('nightstand#1', 'right touching', 'double_bed#1')}),
    ('A plant in the far corner of the room.',
     ['plant'],
     set()),
    ('A plant in the corner of the room.',
     ['plant'],
     set()),
    ('A lamp hangs from the ceiling.',
     ['ceiling_lamp'],
     set()),
    ("There's a window to the left of the bed. A desk is right of the bed.",
     ['double_bed', 'desk'],
     {('desk#1', 'right of', 'double_bed#1')}),
    ('A painting above the bed and a desk to its right.',
     ['double_bed', 'desk'],
     {('desk#1', 'right of', 'double_bed#1')}),
    ('The room has a window, a bed and a desk.',
     ['double_bed', 'desk'],
     set()),
    ('A mirror hangs over the dresser. A stool is in front of the dresser.',
     ['dressing_table', 'stool'],
     {('stool#1', 'in front of', 'dressing_table#1')}),
    ('A desk faces the wall and a chair is in front of it.',
     ['desk', 'chair'],
     {('chair#1', 'in front of', 'desk#1')}),
    ("In my bedroom there's a queen bed and a wardrobe.",
     ['double_bed', 'wardrobe'],
     set()),
    ('In front of the bed there is a rug.',
     ['double_bed', 'rug'],
     {('rug#1', 'in front of', 'double_bed#1')}),
    ('On each side of the bed there is a nightstand.',
     ['double_bed', 'nightstand', 'nightstand'],
     {('nightstand#2', 'left touching', 'double_bed#1'), ('nightstand#1', 'right touching', 'double_bed#1')}),
    ('To the left of the bed is a wardrobe.',
     ['double_bed', 'wardrobe'],
     {('wardrobe#1', 'left of', 'double_bed#1')}),
    ('A wall shelf above the desk.',
     ['shelf', 'desk'],
     {('shelf#1', 'on', 'desk#1')}),
    ('A ceiling lamp is in the middle of the room.',
     ['ceiling_lamp'],
     set()),
    ('A bed, next to the window, and a desk.',
     ['double_bed', 'desk'],
     set()),
    ('The bed is to the left of the desk and the desk is by the window.',
     ['double_bed', 'desk'],
     {('double_bed#1', 'left of', 'desk#1')}),
    ('A desk near the window with a chair tucked under it.',
     ['desk', 'chair'],
     {('chair#1', 'inside', 'desk#1')}),
    ('A sofa near a window.',
     ['sofa'],
     set()),
    ('A TV stand opposite the bed, with a TV on it.',
     ['tv_stand', 'double_bed', 'television'],
     {('television#1', 'on', 'tv_stand#1'), ('tv_stand#1', 'in front of', 'double_bed#1')}),
    ('A nightstand is next to the bed, with a lamp on it.',
     ['nightstand', 'double_bed', 'table_lamp'],
     {('table_lamp#1', 'on', 'nightstand#1'), ('nightstand#1', 'right touching', 'double_bed#1')}),
    ('A bed, two bedside tables and a closet to the left of the bed.',
     ['double_bed', 'nightstand', 'nightstand', 'wardrobe'],
     {('wardrobe#1', 'left of', 'double_bed#1')}),
    ('Two nightstands. Put a plant on each of them.',
     ['nightstand', 'nightstand', 'plant', 'plant'],
     {('plant#1', 'on', 'nightstand#1'), ('plant#2', 'on', 'nightstand#2')}),
    ("There's a king bed. A rug lies under it and a bench is at its foot.",
     ['double_bed', 'rug', 'stool'],
     {('rug#1', 'behind touching', 'double_bed#1'), ('stool#1', 'behind touching', 'double_bed#1')}),
]


@pytest.mark.parametrize("text, want_classes, want_triples", EVERYDAY)
def test_everyday_sentences(text, want_classes, want_triples):
    assert classes(text) == want_classes
    assert triples(text) == want_triples


def test_everyday_sentence_count():
    assert len(EVERYDAY) >= 50


@pytest.mark.parametrize("text, fragment", [
    ("A desk by the window.", "'by the window': dropped"),
    ("A desk by the door.", "room parts are not objects of the scene graph"),
    ("A bed with a nightstand on each side of the wall.", "'on each side of the wall': dropped"),
    ("A bed is along the far wall.", "'along the far wall': dropped"),
    ("There's a window to the left of the bed.", "'a window to the left of': dropped"),
    ("A mirror hangs over the dresser.", "'mirror' is not an object class"),
    ("A plant in the far corner of the room.", "'in the far corner of the room': dropped"),
])
def test_room_parts_are_dropped_with_a_note(text, fragment):
    parsed = parse_text(text)
    assert parsed.graph.objects
    assert any(fragment in n for n in parsed.notes), parsed.notes


def test_room_part_note_reaches_stderr(capsys):
    from pipeline.__main__ import main

    assert main(["generate", "--text", "A desk by the window, a chair in front of it.",
                 "--print-graph"]) == 0
    err = capsys.readouterr().err
    assert "note: 'by the window': dropped" in err


@pytest.mark.parametrize("text, note", [
    ("A sofa faces the TV.", "read as 'in front of'"),
    ("A rug is under the bed.", "at its foot"),
    ("A chair is under the desk.", "tucked under"),
    ("A pendant lamp above the bed.", "hanging over it"),
    ("A shelf above the bed.", "on the wall behind it"),
    ("A bed. Two nightstands, one on each side.", "read as of 'double_bed#1'"),
])
def test_readings_the_text_leaves_open_are_noted(text, note):
    assert any(note in n for n in parse_text(text).notes)


@pytest.mark.parametrize("text", [
    "There's a bed.", "There is a bed.", "It's a bedroom with a bed.", "I'd like a bed.",
    "We'd like a bed.", "I've got a bed.", "In my bedroom there's a bed.",
])
def test_contractions_and_openers(text):
    assert classes(text) == ["double_bed"]


@pytest.mark.parametrize("word, cls", [
    ("queen bed", "double_bed"), ("queen-size bed", "double_bed"),
    ("queen-sized bed", "double_bed"), ("king bed", "double_bed"),
    ("king-size bed", "double_bed"), ("full-size bed", "double_bed"),
    ("California king bed", "double_bed"), ("twin bed", "single_bed"),
    ("twin-size bed", "single_bed"), ("twin XL bed", "single_bed"), ("bench", "stool"),
])
def test_bed_sizes(word, cls):
    assert classes(f"A {word} is in the room.") == [cls]


def test_everyday_graphs_round_trip():
    for text, _, _ in EVERYDAY:
        graph = text_to_graph(text)
        assert text_to_graph(graph_to_text(graph)) == graph, text
