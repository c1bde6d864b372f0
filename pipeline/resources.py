"""Where the package finds what it ships and where it keeps its working folders.

The shipped data lives in ``scenes/`` at the top of the repository (meshes, checkpoints, the
default refinement target, example graphs and layouts). A wheel installs that folder as the
package ``pipeline._scenes`` (see ``[tool.setuptools.package-dir]`` in pyproject.toml), and an
editable install maps the same name onto ``scenes/``, so :func:`shipped` finds the files through
:mod:`importlib.resources` in both cases. A checkout used without installing it (only on
``PYTHONPATH``) falls back to ``scenes/`` beside the package.

Working folders (``data/`` caches, ``runs/`` training states, ``out/`` results) go under
:data:`WORK_ROOT`: the repository root in a checkout, else the current folder.
"""
from __future__ import annotations

import importlib.resources
from functools import lru_cache
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
CHECKOUT: Path | None = _ROOT if (_ROOT / "pyproject.toml").is_file() else None
"""The repository root when the package runs from a checkout (editable install), else None."""
WORK_ROOT = CHECKOUT if CHECKOUT is not None else Path.cwd()


@lru_cache(maxsize=1)
def scenes_dir() -> Path:
    """The folder of shipped data: ``scenes/`` in a checkout, ``pipeline/_scenes`` in a wheel."""
    try:
        return Path(str(importlib.resources.files("pipeline._scenes")))
    except ModuleNotFoundError:  # a checkout on PYTHONPATH, not installed
        return _ROOT / "scenes"


def shipped(*parts: str) -> Path:
    """A shipped file or folder, e.g. ``shipped("checkpoints", "sln.pt")``."""
    return scenes_dir().joinpath(*parts)
