"""Scene graphs written about neighbours (relations.sample_neighbour_graph) and their use in
training (TrainSettings.neighbour_fraction) and evaluation (quality.neighbour_test_graphs)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.apps.quality import neighbour_test_graphs
from pipeline.data.layout import Layout
from pipeline.data.relations import layout_relation_matrix, sample_neighbour_graph
from pipeline.errors import InputError
from pipeline.generator.train import TrainSettings, training_batch
from pipeline.graph import vocab


def room() -> Layout:
    """A bed with a night stand flush on its right and a lamp on it, a wardrobe 3 cm left of the
    bed, and a desk 2 m in front of it with a chair 0.3 m before the desk."""
    boxes = np.array([
        [1.0, 2.0, 0.0, 2.6, 4.0, 0.5],    # 0 double bed
        [2.6, 3.5, 0.0, 3.1, 4.0, 0.55],   # 1 night stand, flush right of the bed
        [2.75, 3.65, 0.55, 2.95, 3.85, 1.0],  # 2 table lamp on it
        [0.37, 2.0, 0.0, 0.97, 3.2, 2.0],  # 3 wardrobe, 3 cm left of the bed
        [1.0, 0.2, 0.0, 2.2, 0.8, 0.75],   # 4 desk
        [1.4, 0.8 + 0.3, 0.0, 1.9, 1.6, 0.9],  # 5 chair, 0.3 m behind the desk (larger y)
    ])
    return Layout.from_arrays((5.0, 5.0, 2.8), ["double_bed", "nightstand", "table_lamp",
                                                 "wardrobe", "desk", "chair"], boxes, [0] * 6)


def test_every_standing_object_is_related_to_a_near_partner_with_the_true_predicate():
    lay = room()
    m = layout_relation_matrix(lay)
    for seed in range(20):
        g = sample_neighbour_graph(lay, np.random.default_rng(seed))
        assert g.objects == sample_neighbour_graph(lay, np.random.default_rng(seed)).objects
        assert g.relations == sample_neighbour_graph(lay, np.random.default_rng(seed)).relations
        assert (2, "on", 1) in g.relations  # every "on" pair, once
        pairs = [(s, o) for s, _, o in g.relations]
        assert len(set(frozenset(p) for p in pairs)) == len(pairs)  # no pair twice
        for s, p, o in g.relations:
            assert p == vocab.PREDICATES[m[s, o]]  # read off the layout
            if p != "on":
                assert 2 not in (s, o)  # the lamp is carried: only its "on" edge
        subjects = [s for s, p, _ in g.relations if p != "on"]
        # Each object standing on nothing is a subject at most once, and at least the first in
        # the random order finds a partner, so all five standing objects get one here.
        assert sorted(subjects) == [0, 1, 3, 4, 5]
    # Each subject's partner is one of its two nearest free ones: of the standing partners
    # nearer than the one it took, at most one was free then (the others are related to it).
    lo, hi = lay.boxes[:, :2], lay.boxes[:, 3:5]  # unrotated: the footprints
    gap = np.maximum(np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None]), 0).max(-1)
    for seed in range(20):
        g = sample_neighbour_graph(lay, np.random.default_rng(seed))
        related = {frozenset((s, o)) for s, _, o in g.relations}
        for s, p, o in g.relations:
            if p == "on":
                continue
            nearer_free = [j for j in range(6) if j not in (s, o, 2) and gap[s, j] < gap[s, o]
                           and frozenset((s, j)) not in related]
            assert len(nearer_free) <= 1, (seed, s, o, nearer_free)


def test_nearest_one_takes_the_closest_free_partner():
    lay = room()
    for seed in range(5):
        g = sample_neighbour_graph(lay, np.random.default_rng(seed), nearest=1)
        # Bed and night stand are each other's nearest (flush): whichever comes first takes
        # the other, so the pair is always there, with the predicate from its side.
        touching = [(s, p, o) for s, p, o in g.relations if {s, o} == {0, 1}]
        assert touching in ([(1, "left touching", 0)], [(0, "right touching", 1)])


@pytest.mark.parametrize("nearest", [0, -1, 1.5, True])
def test_bad_nearest_is_refused(nearest):
    with pytest.raises(InputError, match="nearest"):
        sample_neighbour_graph(room(), np.random.default_rng(0), nearest=nearest)


def test_training_batches_take_neighbour_graphs_at_the_set_fraction():
    layouts = [room()] * 4
    plain = training_batch(layouts, [0, 1, 2, 3], np.random.default_rng(0), max_partners=3)
    again = training_batch(layouts, [0, 1, 2, 3], np.random.default_rng(0), max_partners=3,
                           neighbour_fraction=0.0)
    assert np.array_equal(plain.triples.numpy(), again.triples.numpy())  # 0: the old draws
    rng, expected = np.random.default_rng(1), []
    for _ in range(4):
        rng.random()  # the neighbour_fraction draw
        expected.append(sample_neighbour_graph(room(), rng))
    batch = training_batch(layouts, [0, 1, 2, 3], np.random.default_rng(1), neighbour_fraction=1.0)
    # Per graph: its relations plus one room edge per object (the collated triples).
    assert batch.triples.shape[0] == sum(len(g.relations) + g.num_objects for g in expected)


@pytest.mark.parametrize("value", [-0.1, 1.5])
def test_train_settings_refuse_a_bad_neighbour_fraction(value):
    with pytest.raises(InputError, match="neighbour-fraction"):
        TrainSettings(neighbour_fraction=value)


def test_neighbour_test_graphs_are_seeded_and_read_off_their_rooms():
    rooms = [room()] * 6
    a, b = neighbour_test_graphs(rooms, 6, 0), neighbour_test_graphs(rooms, 6, 0)
    assert [t.graph.relations for t in a] == [t.graph.relations for t in b]
    for t in a:
        assert t.kind == "neighbour"
        assert [o.cls for o in t.graph.objects] == list(t.reference.classes)
        m = layout_relation_matrix(t.reference)
        assert all(p == vocab.PREDICATES[m[s, o]] for s, p, o in t.graph.relations)
