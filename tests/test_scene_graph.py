"""The scene-graph data model (pipeline/scene_graph.py): both JSON forms and every validation."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.graph import vocab
from pipeline.errors import InputError
from pipeline.graph.scene_graph import SCENE_GRAPH_FORMAT, GraphObject, SceneGraph, load_scene_graph


def two(relations=(), **kw) -> dict:
    data = {"objects": [{"class": "double_bed"}, {"class": "nightstand", "attribute": "short"}],
            "relations": [list(r) for r in relations]}
    data.update(kw)
    return data


def test_vocabulary_special_entries():
    assert vocab.OBJECT_CLASSES[0] == "__room__" and vocab.PREDICATES[0] == "__in_room__"
    assert vocab.ATTRIBUTES[0] == "none"
    assert len(vocab.FRONT_BEDROOM_CLASSES) == 21
    assert {"table_lamp", "television", "rug", "plant"} <= set(vocab.OBJECT_CLASSES)
    assert set(vocab.PREDICATES[1:]) == {
        "left of", "right of", "behind", "in front of", "left touching", "right touching",
        "front touching", "behind touching", "inside", "surrounding", "on"}


def test_json_form_parses_and_round_trips():
    g = SceneGraph.from_json(two([(1, "right touching", 0)]))
    assert g.objects == (GraphObject("double_bed"), GraphObject("nightstand", "short"))
    assert g.relations == ((1, "right touching", 0),)
    data = g.to_json()
    assert data["format"] == SCENE_GRAPH_FORMAT
    assert SceneGraph.from_json(json.loads(json.dumps(data))) == g


def test_word_form():
    g = SceneGraph.from_json({
        "objects": ["double_bed", "nightstand:1", "nightstand:2", "tall wardrobe"],
        "relations": [["nightstand:1", "right touching", "double_bed"],
                      ["nightstand:2", "left touching", "double_bed"],
                      ["wardrobe", "left of", "double_bed"],          # by class:tag ...
                      ["tall wardrobe", "behind", "nightstand:1"]],    # ... or by the full word
    })
    assert [o.cls for o in g.objects] == ["double_bed", "nightstand", "nightstand", "wardrobe"]
    assert [o.attribute for o in g.objects] == ["none", "none", "none", "tall"]
    assert g.relations == ((1, "right touching", 0), (2, "left touching", 0),
                           (3, "left of", 0), (3, "behind", 1))
    # The word form and the index form describe the same graph.
    assert SceneGraph.from_json(g.to_json()) == g
    assert SceneGraph.from_words(["sofa"], []) == SceneGraph((GraphObject("sofa"),))


def test_to_indices_appends_the_room_node_and_its_edges():
    g = SceneGraph.from_json(two([(1, "left of", 0)]))
    classes, attributes, triples = g.to_indices()
    assert classes.tolist() == [vocab.CLASS_INDEX["double_bed"], vocab.CLASS_INDEX["nightstand"], 0]
    assert attributes.tolist() == [0, vocab.ATTRIBUTE_INDEX["short"], 0]
    in_room = vocab.PREDICATE_INDEX["__in_room__"]
    assert triples.tolist() == [[1, vocab.PREDICATE_INDEX["left of"], 0],
                                [0, in_room, 2], [1, in_room, 2]]
    assert triples.dtype == np.int64
    # No relations: only room edges, still (T, 3).
    assert SceneGraph((GraphObject("sofa"),)).to_indices()[2].shape == (1, 3)


def test_graph_stores_tuples_and_never_shares_the_callers_lists():
    objects = [GraphObject("sofa"), GraphObject("desk")]
    relations = [[0, "left of", 1]]
    g = SceneGraph(objects, relations)
    objects.append(GraphObject("chair"))
    relations[0][1] = "behind"
    assert g.num_objects == 2 and g.relations == ((0, "left of", 1),)
    hash(g)  # hashable: usable as a cache key
    h = g.with_attributes(["large", "none"])
    assert h.objects[0].attribute == "large" and g.objects[0].attribute == "none"
    with pytest.raises(ValueError):
        g.with_attributes(["large"])  # one per object


@pytest.mark.parametrize("data, match", [
    (two(objects=[{"class": "bed"}]), r"objects\[0\]\.class: unknown object class 'bed'"),
    (two(objects=[{"class": "__room__"}]), "unknown object class '__room__'"),
    (two(objects=[{"class": "sofa", "attribute": "huge"}]),
     r"objects\[0\]\.attribute: unknown attribute 'huge'; use one of 'none'"),
    (two([(0, "above", 1)]), r"relations\[0\]: unknown predicate 'above'; use one of 'left of'"),
    (two([(0, "__in_room__", 1)]), "added automatically"),
    (two([(0, "left of", 2)]), r"object index 2 is out of range; objects are numbered 0\.\.1"),
    (two([(-1, "left of", 1)]), "subject index -1 is out of range"),
    (two([(1, "left of", 1)]), "object 1 is related to itself"),
    (two([(0, "left of", 1), (0, "left of", 1)]),
     r"relations\[1\]: duplicate relation \[0, 'left of', 1\]"),
    (two(objects=[]), "'objects' is empty"),
    ({"relations": []}, "missing key 'objects'"),
    ([], "expected a JSON object"),
    (two(format="sln-scene-graph/9"), "unsupported format 'sln-scene-graph/9'"),
    (two(objects={"class": "sofa"}), "'objects' must be a list"),
    ({"objects": ["sofa"], "relations": {"0": 1}}, "'relations' must be a list"),
    (two([(0, "left of")]), r"relations\[0\] must be \[subject_index, predicate, object_index\]"),
    (two([("0", "left of", 1)]), "must be \\[subject_index"),
    (two([(True, "left of", 1)]), "must be \\[subject_index"),      # a bool is no index
    (two(objects=[{"class": "sofa"}, 3]), r"objects\[1\] must be"),
    ({"objects": ["sofa", "sofa"]}, "'sofa' is used twice; tag them 'sofa:1', 'sofa:2'"),
    ({"objects": ["tall sofa", "sofa"]}, "is used twice"),
    ({"objects": ["very tall sofa"]}, r"must be '\[attribute \]class\[:tag\]'"),
    ({"objects": ["huge sofa"]}, "unknown attribute 'huge'"),
    ({"objects": ["sofa", "desk"], "relations": [["sofa", "left of", "bed"]]},
     "object 'bed' is not among the objects \\['desk', 'sofa'\\]"),
    ({"objects": ["sofa", "desk"], "relations": [[0, "left of", 1]]},
     "must be \\[subject_name, predicate, object_name\\]"),
    ({"objects": ["sofa", "desk"], "relations": [["sofa", "left of", "sofa"]]},
     "related to itself"),
])
def test_every_validation_error_is_one_line_naming_the_field(data, match):
    with pytest.raises(InputError, match=match) as info:
        SceneGraph.from_json(data)
    assert "\n" not in str(info.value)


def test_direct_construction_validates_too():
    with pytest.raises(InputError, match="unknown object class 'lamp'"):
        SceneGraph((GraphObject("lamp"),))
    with pytest.raises(InputError, match="'objects' is empty"):
        SceneGraph(())


def test_load_scene_graph_files(tmp_path):
    good = tmp_path / "g.json"
    good.write_text(json.dumps({"objects": ["sofa", "desk"], "relations": [["sofa", "left of", "desk"]]}))
    assert load_scene_graph(good).relations == ((0, "left of", 1),)
    broken = tmp_path / "broken.json"
    broken.write_text('{"objects": ["sofa",\n ]')
    with pytest.raises(InputError, match=r"broken\.json' is not valid JSON \(line 2, column 2"):
        load_scene_graph(broken)
    with pytest.raises(InputError, match="does not exist"):
        load_scene_graph(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"objects": ["spaceship"]}))
    with pytest.raises(InputError, match=r"bad\.json: scene graph: objects\[0\]\.class"):
        load_scene_graph(bad)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match="cannot read scene graph file"):
        load_scene_graph(binary)
