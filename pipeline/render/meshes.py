"""The mesh library: canonical furniture meshes, their retrieval by box proportions, and the
room shell.

Canonical pose (what is stored): front faces ``-Y``, ``Z`` up, vertices fitted to the unit box
``[-0.5, 0.5]^3`` (the bounding box of each mesh is exactly that cube). Each mesh also records the
size in metres it was designed at (``reference_size``), whose proportions drive retrieval.

The shipped meshes (``scenes/meshes``) are built by :mod:`.mesh_catalogue`. Retrieval as in
section 3.2 of the paper: :meth:`MeshLibrary.retrieve` picks, within the object's class, the mesh
whose box proportions are closest to the object's box (distance between scale-free log sizes),
and the renderer fits it to the box: scale by the box size, rotate by the yaw, translate to the
box centre.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..resources import shipped

MESH_INDEX_FORMAT = "sln-mesh-index/1"
DEFAULT_MESH_DIR = shipped("meshes")


# ============================================================================ data + retrieval
@dataclass(frozen=True)
class CanonicalMesh:
    """One furniture mesh in canonical pose.

    Members:
        name: file stem, e.g. ``"double_bed_1"``.
        cls: object class.
        vertices: (V, 3) float32 in ``[-0.5, 0.5]^3`` (its bounding box is that cube).
        faces: (F, 3) int32, counter-clockwise seen from outside (outward normals).
        reference_size: (3,) the size in metres the mesh was designed at (width along x,
            depth along y, height along z).
    """

    name: str
    cls: str
    vertices: np.ndarray
    faces: np.ndarray
    reference_size: tuple[float, float, float]

    def fitted(self, size: Sequence[float], yaw: float = 0.0,
               center: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """(V, 3) float64 vertices fitted to a box of ``size`` rotated by ``yaw`` about +Z
        (counter-clockwise from above) and centred at ``center``."""
        v = self.vertices.astype(np.float64) * np.asarray(size, dtype=np.float64)
        c, s = math.cos(yaw), math.sin(yaw)
        x = c * v[:, 0] - s * v[:, 1]
        y = s * v[:, 0] + c * v[:, 1]
        return np.stack([x, y, v[:, 2]], 1) + np.asarray(center, dtype=np.float64)


def proportion_distance(size_a: Sequence[float], size_b: Sequence[float]) -> float:
    """Scale-free distance between two box sizes: L2 between log sizes minus their mean.

    Two boxes with the same proportions (one a scaled copy of the other) are at distance 0.
    """
    la = np.log(np.maximum(np.asarray(size_a, dtype=np.float64), 1e-4))
    lb = np.log(np.maximum(np.asarray(size_b, dtype=np.float64), 1e-4))
    return float(np.linalg.norm((la - la.mean()) - (lb - lb.mean())))


class MeshLibrary:
    """Canonical meshes per class, with retrieval by box proportions.

    Build with :meth:`load` (the committed files) or from a dict ``class -> [CanonicalMesh]``.
    """

    def __init__(self, meshes: dict[str, Sequence[CanonicalMesh]]):
        self._meshes = {cls: tuple(items) for cls, items in meshes.items()}
        for cls, items in self._meshes.items():
            if not items:
                raise ValueError(f"mesh library: class {cls!r} has no meshes")

    @classmethod
    def load(cls, directory: str | Path | None = None) -> "MeshLibrary":
        """Read ``index.json`` and the PLY files it lists (default: ``scenes/meshes``)."""
        return _load_library(str(Path(directory) if directory is not None else DEFAULT_MESH_DIR))

    @property
    def classes(self) -> list[str]:
        return sorted(self._meshes)

    def variants(self, cls: str) -> tuple[CanonicalMesh, ...]:
        if cls not in self._meshes:
            raise InputError(
                f"mesh library: no meshes for class {cls!r}; regenerate them with "
                "`python -m pipeline.render.mesh_catalogue`"
            )
        return self._meshes[cls]

    def retrieve(self, cls: str, size: Sequence[float] | None = None) -> CanonicalMesh:
        """The mesh of ``cls`` whose box proportions are closest to ``size`` (metres, (3,)).

        Without a size the class's first variant is returned. Ties go to the earlier variant.
        """
        items = self.variants(cls)
        if size is None:
            return items[0]
        size = np.asarray(size, dtype=np.float64)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InputError(f"mesh retrieval: size must be three positive numbers, got {size!r}")
        dists = [proportion_distance(size, m.reference_size) for m in items]
        return items[int(np.argmin(dists))]


@lru_cache(maxsize=4)
def _load_library(directory: str) -> MeshLibrary:
    import trimesh

    root = Path(directory)
    index_path = root / "index.json"
    if not index_path.exists():
        raise InputError(
            f"mesh library: {index_path} does not exist; generate it with "
            "`python -m pipeline.render.mesh_catalogue`"
        )
    index = json.loads(index_path.read_text(encoding="utf-8"))
    if index.get("format") != MESH_INDEX_FORMAT:
        raise InputError(f"mesh library: {index_path} is not a {MESH_INDEX_FORMAT!r} index")
    meshes: dict[str, list[CanonicalMesh]] = {}
    for entry in index["meshes"]:
        mesh = trimesh.load(root / entry["file"], process=False, force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=np.float32)
        faces = np.asarray(mesh.faces, dtype=np.int32)
        vertices.setflags(write=False)
        faces.setflags(write=False)
        meshes.setdefault(entry["class"], []).append(CanonicalMesh(
            entry["name"], entry["class"], vertices, faces, tuple(entry["reference_size"])))
    return MeshLibrary(meshes)


def merge_meshes(parts: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """Concatenate meshes into one.

    Args:
        parts: O pairs ``(vertices (V_i, 3), faces (F_i, 3))``.
    Returns:
        vertices (sum V_i, 3), faces (sum F_i, 3) int64 re-indexed, vertex_owner (sum V_i,) int64
        and face_owner (sum F_i,) int64: the index i of the part each vertex / face came from.
    """
    vs, fs, vo, fo = [], [], [], []
    offset = 0
    for i, (v, f) in enumerate(parts):
        v = np.asarray(v)
        f = np.asarray(f, dtype=np.int64)
        vs.append(v)
        fs.append(f + offset)
        vo.append(np.full(len(v), i, np.int64))
        fo.append(np.full(len(f), i, np.int64))
        offset += len(v)
    return np.concatenate(vs), np.concatenate(fs), np.concatenate(vo), np.concatenate(fo)


def room_shell(room_size: Sequence[float], ceiling: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Floor, four walls and (optionally) the ceiling of the room box, normals facing inwards.

    Returns:
        vertices (4 * Q, 3) float64 and faces (2 * Q, 3) int64, Q = 6 (5 without the ceiling).
        Each quad has its own four vertices.
    """
    x, y, z = (float(v) for v in room_size)
    # Corners listed counter-clockwise as seen from inside the room (so normals point inwards).
    quads = [
        [(0, 0, 0), (x, 0, 0), (x, y, 0), (0, y, 0)],  # floor, normal +Z
        [(0, 0, 0), (0, 0, z), (x, 0, z), (x, 0, 0)],  # y = 0 wall, normal +Y
        [(0, y, 0), (x, y, 0), (x, y, z), (0, y, z)],  # y = Y wall, normal -Y
        [(0, 0, 0), (0, y, 0), (0, y, z), (0, 0, z)],  # x = 0 wall, normal +X
        [(x, 0, 0), (x, 0, z), (x, y, z), (x, y, 0)],  # x = X wall, normal -X
    ]
    if ceiling:
        quads.append([(0, 0, z), (0, y, z), (x, y, z), (x, 0, z)])  # normal -Z
    vertices = np.array([p for q in quads for p in q], dtype=np.float64)
    faces = np.array([[4 * i, 4 * i + 1, 4 * i + 2] for i in range(len(quads))]
                     + [[4 * i, 4 * i + 2, 4 * i + 3] for i in range(len(quads))], dtype=np.int64)
    return vertices, faces
