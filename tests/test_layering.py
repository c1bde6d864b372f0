"""The package's import graph: each stage imports only the stages below it (bench.import_graph)."""
from pathlib import Path

from bench import import_graph as ig

ROOT = Path(__file__).resolve().parents[1]


def test_no_back_arrows_and_no_cycles():
    g = ig.graph(ROOT)
    assert all(ig.rank(name) is not None for name in g), [n for n in g if ig.rank(n) is None]
    assert ig.back_arrows(g) == []
    assert ig.cycles(g) == []


def test_library_never_imports_commands_and_inference_never_imports_training():
    g = ig.graph(ROOT)
    for name, targets in g.items():
        if ig.library(name):
            assert not [t for t in targets if ig.stage(t) == "commands"], name

    def reach(start):
        seen, todo = set(), [start]
        while todo:
            for t in g[todo.pop()] - seen:
                seen.add(t)
                todo.append(t)
        return seen

    assert "pipeline.generator.train" not in reach("pipeline.generator.sampling")


def test_back_arrows_are_found():
    g = {"pipeline.graph.vocab": {"pipeline.render.camera"}, "pipeline.render.camera": set()}
    assert ig.back_arrows(g) == [("pipeline.graph.vocab", "pipeline.render.camera")]
    assert ig.cycles({"pipeline.data.a": {"pipeline.data.b"}, "pipeline.data.b": {"pipeline.data.a"}})
