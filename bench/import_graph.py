"""The import graph of ``pipeline/`` as the code declares it: modules, floors, back-arrows, cycles.

    python -m bench.import_graph [ROOT]     # ROOT: a checkout (default: this one)

Every ``import`` / ``from ... import`` of a ``pipeline`` module counts, at module level or inside
a function (a lazy import is still a dependency). *Floors*: the length of the longest import
chain (a module importing nothing of the package is on floor 1). *Back-arrows*: imports of a
module of a later stage in :data:`STAGES` (an upward arrow). *Cycles*: strongly connected
groups of modules. ``tests/test_layering.py`` fails on any back-arrow or cycle.
"""
from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

# Stage order, lowest first: a module may import its own stage and the stages before it.
STAGES = ("errors", "io", "resources", "graph", "data", "post", "eval", "generator", "render",
          "refine", "apps", "commands", "__init__", "__main__")


def modules(root: Path) -> dict[str, Path]:
    """Dotted name -> file for every module under ``root/pipeline``."""
    out = {}
    for path in sorted((root / "pipeline").rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package modules that module ``name`` imports (module or function level)."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rsplit(".", 1)[0]
    found = set()

    def add(target: str) -> None:
        while target and target not in known:  # `from pkg.mod import name`: the module
            target = target.rsplit(".", 1)[0] if "." in target else ""
        if target and target != name:
            found.add(target)

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "pipeline":
                    add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "pipeline":
                continue
            for alias in node.names:  # `from pkg import module` imports that module
                full = f"{mod}.{alias.name}"
                add(full if full in known else mod)
    return found


def graph(root: Path) -> dict[str, set[str]]:
    mods = modules(root)
    known = set(mods)
    return {name: imports(name, path, known) for name, path in mods.items()}


# Before the reshape (issue 12) the modules were flat; each one's stage today, so the old
# graph can be measured against the same order.
FLAT_HOME = {
    "vocab": "graph", "scene_graph": "graph", "text": "graph", "layout": "data",
    "relations": "data", "procedural": "data", "dataset": "data", "front3d": "data",
    "repair": "post", "settle": "post", "metrics": "eval", "model": "generator",
    "train": "generator", "sampling": "generator", "baselines": "generator", "meshes": "render",
    "camera": "render", "render": "render", "exr": "render", "targets": "render",
    "plot": "render", "refine": "refine", "refine_run": "refine", "exemplar": "apps",
    "pictures": "apps", "export": "apps", "generation": "apps", "evaluate": "apps",
}


def stage(name: str) -> str:
    parts = name.split(".")
    if len(parts) == 1:
        return "__init__"
    if len(parts) == 2 and parts[1] in FLAT_HOME:
        return FLAT_HOME[parts[1]]
    return parts[1]


def rank(name: str) -> int | None:
    s = stage(name)
    return STAGES.index(s) if s in STAGES else None


def back_arrows(g: dict[str, set[str]]) -> list[tuple[str, str]]:
    out = []
    for a, targets in g.items():
        for b in targets:
            ra, rb = rank(a), rank(b)
            if ra is None or rb is None or rb > ra:
                out.append((a, b))
    return sorted(out)


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    sys.setrecursionlimit(10000)
    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def floors(g: dict[str, set[str]]) -> dict[str, int]:
    """Floor of each module: 1 + the highest floor it imports (cycles cut where met)."""
    memo: dict[str, int] = {}

    def floor(v, seen=()):
        if v in memo:
            return memo[v]
        if v in seen:
            return 0
        f = 1 + max((floor(w, seen + (v,)) for w in g.get(v, ())), default=0)
        memo[v] = f
        return f

    return {v: floor(v) for v in g}


def library(name: str) -> bool:
    """A library module: not a CLI module, not the package's own __init__/__main__."""
    return stage(name) not in ("commands", "__init__", "__main__")


def summary(root: Path) -> dict:
    g = graph(root)
    lib = {k: v for k, v in g.items() if library(k) and not k.endswith("__init__")}
    fl = floors({k: {t for t in v if library(t)} for k, v in lib.items()})
    return {
        "modules": len([k for k, p in modules(root).items() if p.name != "__init__.py"]),
        "library_modules": len([k for k in lib if not modules(root)[k].name == "__init__.py"]),
        "floors": max(fl.values()) if fl else 0,
        "back_arrows": back_arrows(g),
        "cycles": cycles(g),
        "library_imports_commands": sorted(a for a, t in lib.items()
                                           if any(stage(b) == "commands" for b in t)),
        "lines_over_600": sorted((k, n) for k, p in modules(root).items()
                                 if (n := len(p.read_text().splitlines())) > 600),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", nargs="?", default=str(Path(__file__).resolve().parents[1]))
    args = p.parse_args(argv)
    s = summary(Path(args.root))
    print(f"modules: {s['modules']} (library: {s['library_modules']})")
    print(f"import floors (longest chain of library modules): {s['floors']}")
    print(f"back-arrows (against the stage order): {len(s['back_arrows'])}")
    for a, b in s["back_arrows"]:
        print(f"  {a} -> {b}")
    print(f"cycles: {len(s['cycles'])}")
    for c in s["cycles"]:
        print("  " + " <-> ".join(c))
    print(f"library modules importing commands: {s['library_imports_commands']}")
    print(f"modules over 600 lines: {s['lines_over_600']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
