"""Export a layout as a glTF binary scene (GLB, trimesh) or a Mitsuba 3 scene XML.

Both exports place the furniture meshes of :mod:`pipeline.render.meshes` (the ones the refinement
renders) and a room shell: the floor and the left, right and back walls. In the GLB the near
``y = 0`` wall and the ceiling are left out so that viewers can look in; the Mitsuba scene has
them (the camera stands inside, in front of the near wall) unless ``closed_room=False``.

* **GLB** (:func:`layout_to_glb`): one node per object named ``<class>_<k>`` (k counts objects
  of that class in layout order: ``nightstand_0``, ``nightstand_1``), plus ``room_floor`` and
  ``room_walls``; a PBR material per class. glTF is Y-up, so the scene is rotated from the
  room frame (Z up) by ``(x, y, z) -> (x, z, -y)``; Blender's importer turns it back to Z up.
* **Mitsuba XML** (:func:`layout_to_mitsuba_xml`): ``scene.xml`` plus one PLY per object
  beside it (``meshes/<name>.ply``, room frame, metres), a diffuse BSDF per class, a
  rectangular area light below the ceiling, a weak constant fill light, a ``path`` integrator
  and the refinement camera (:meth:`pipeline.render.camera.Camera.for_room` unless another is given).
  ``mitsuba scene.xml`` or ``mi.load_file`` renders it.

Library code: no Mitsuba variant is chosen here (the caller sets one before ``mi.load_file``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np

from ..graph import vocab
from ..render.camera import Camera
from ..errors import InputError
from ..io import atomic_dir, atomic_file, write_bytes
from ..render.palette import CLASS_ALBEDO
from ..data.layout import Layout

CLASS_COLORS = CLASS_ALBEDO  # the export's name for the albedos of pipeline.render.palette
FLOOR_COLOR = (0.32, 0.22, 0.14)
WALL_COLOR = (0.80, 0.78, 0.74)
WALL_THICKNESS_M = 0.05


@dataclass(frozen=True)
class ExportSettings:
    """Members:
        walls: include the floor and the left/right/back walls.
        closed_room: the Mitsuba export also closes the room with the near wall (behind the
            camera) and the ceiling, so light bounces as in a real room (GLB never does, so
            viewers can look in).
        spp: samples per pixel written into the XML's sampler.
        max_depth: path length of the XML's ``path`` integrator.
        light_radiance: radiance of the ceiling area light (it covers 64 % of the ceiling).
        fill_radiance: radiance of the constant environment fill light.
    """

    walls: bool = True
    closed_room: bool = True
    spp: int = 64
    max_depth: int = 6
    light_radiance: float = 2.0
    fill_radiance: float = 0.15

    def __post_init__(self):
        if self.spp < 1 or self.max_depth < 1:
            raise InputError(f"export: spp ({self.spp}) and max_depth ({self.max_depth}) must be >= 1")


@dataclass(frozen=True)
class NamedMesh:
    """A mesh in the room frame (metres, Z up) and its name / class (``"__room__"`` for shell)."""

    name: str
    cls: str
    mesh: "object"  # trimesh.Trimesh


def object_names(layout: Layout) -> list[str]:
    """``<class>_<k>`` per object, k counting objects of the same class in layout order."""
    seen: dict[str, int] = {}
    names = []
    for o in layout.objects:
        k = seen.get(o.cls, 0)
        seen[o.cls] = k + 1
        names.append(f"{o.cls}_{k}")
    return names


def placed_object_meshes(layout: Layout, library=None) -> list[NamedMesh]:
    """Every object's furniture mesh (retrieved by box proportions from
    :class:`pipeline.render.meshes.MeshLibrary`, as the renderer does), fitted to its box and rotated by
    its yaw, in the room frame."""
    import trimesh

    from ..render.meshes import MeshLibrary

    library = library if library is not None else MeshLibrary.load()
    out = []
    for name, obj in zip(object_names(layout), layout.objects):
        canon = library.retrieve(obj.cls, obj.size)
        vertices = canon.fitted(obj.size, obj.yaw, obj.center)  # (V, 3) metres
        mesh = trimesh.Trimesh(vertices, np.asarray(canon.faces), process=False)
        out.append(NamedMesh(name, obj.cls, mesh))
    return out


def room_meshes(room_size: Sequence[float], *, closed: bool = False) -> list[NamedMesh]:
    """The floor (top face at z = 0) and the left, right and back walls, as slabs outside the
    room; ``closed`` adds the near ``y = 0`` wall and the ceiling (``room_closure``)."""
    import trimesh

    x, y, z = (float(v) for v in room_size)
    t = WALL_THICKNESS_M

    def slab(lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return trimesh.creation.box(extents=hi - lo,
                                    transform=trimesh.transformations.translation_matrix((lo + hi) / 2))

    floor = slab((-t, -t, -t), (x + t, y + t, 0.0))
    walls = trimesh.util.concatenate([
        slab((-t, 0.0, 0.0), (0.0, y + t, z)),        # left  (x = 0)
        slab((x, 0.0, 0.0), (x + t, y + t, z)),        # right (x = X)
        slab((0.0, y, 0.0), (x, y + t, z)),            # back  (y = Y)
    ])
    out = [NamedMesh("room_floor", vocab.ROOM_CLASS, floor),
           NamedMesh("room_walls", vocab.ROOM_CLASS, walls)]
    if closed:
        closure = trimesh.util.concatenate([
            slab((-t, -t, 0.0), (x + t, 0.0, z + t)),  # near (y = 0), behind the camera
            slab((-t, -t, z), (x + t, y + t, z + t)),  # ceiling
        ])
        out.append(NamedMesh("room_closure", vocab.ROOM_CLASS, closure))
    return out


def scene_meshes(layout: Layout, settings: ExportSettings | None = None, *,
                 closed: bool = False) -> list[NamedMesh]:
    settings = settings or ExportSettings()
    meshes = placed_object_meshes(layout)
    if settings.walls:
        meshes += room_meshes(layout.room_size, closed=closed)
    return meshes


def _color(item: NamedMesh) -> tuple[float, float, float]:
    if item.cls == vocab.ROOM_CLASS:
        return FLOOR_COLOR if item.name == "room_floor" else WALL_COLOR  # walls, closure
    return CLASS_COLORS.get(item.cls, (0.5, 0.5, 0.5))


# ---------------------------------------------------------------------------------- GLB
# room frame (Z up) -> glTF (Y up): (x, y, z) -> (x, z, -y)
ROOM_TO_GLTF = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])


def layout_to_glb(layout: Layout, path: str | Path, settings: ExportSettings | None = None) -> Path:
    """Write the layout as a GLB file (see the module docstring); returns the path."""
    import trimesh
    from trimesh.visual.material import PBRMaterial


    scene = trimesh.Scene()
    for item in scene_meshes(layout, settings):
        mesh = item.mesh.copy()
        mesh.apply_transform(ROOM_TO_GLTF)
        rgb = [int(round(255 * c)) for c in _color(item)]  # glTF's baseColorFactor is linear
        # double-sided like the Mitsuba export, so a face wound the other way is not culled
        mat = PBRMaterial(name=item.cls if item.cls != vocab.ROOM_CLASS else item.name,
                          baseColorFactor=rgb + [255], metallicFactor=0.0, roughnessFactor=0.8,
                          doubleSided=True)
        mesh.visual = trimesh.visual.TextureVisuals(material=mat)
        scene.add_geometry(mesh, node_name=item.name, geom_name=item.name)
    path = Path(path)
    write_bytes(path, scene.export(file_type="glb"))
    return path


# -------------------------------------------------------------------------------- Mitsuba
def _v(values) -> str:
    return ", ".join(f"{float(v):.6g}" for v in values)


def mitsuba_scene_xml(layout: Layout, mesh_files: Sequence[tuple[NamedMesh, str]],
                      camera: Camera, settings: ExportSettings) -> str:
    """The scene XML text for meshes already written at the given relative paths."""
    x, y, z = layout.room_size
    lines = ['<?xml version="1.0" encoding="utf-8"?>',
             "<!-- sln-mitsuba layout export: room frame, metres, Z up -->",
             '<scene version="3.0.0">',
             f'    <integrator type="path"><integer name="max_depth" value="{settings.max_depth}"/>'
             "</integrator>",
             '    <sensor type="perspective">',
             '        <string name="fov_axis" value="x"/>',
             f'        <float name="fov" value="{camera.fov_deg:.6g}"/>',
             '        <float name="near_clip" value="0.01"/>',
             '        <transform name="to_world">',
             f'            <lookat origin="{_v(camera.origin)}" target="{_v(camera.target)}" '
             f'up="{_v(camera.up)}"/>',
             "        </transform>",
             f'        <sampler type="independent"><integer name="sample_count" '
             f'value="{settings.spp}"/></sampler>',
             '        <film type="hdrfilm">',
             f'            <integer name="width" value="{camera.width}"/>',
             f'            <integer name="height" value="{camera.height}"/>',
             '            <string name="pixel_format" value="rgb"/>',
             '            <rfilter type="gaussian"/>',
             "        </film>",
             "    </sensor>"]
    materials = {}
    for item, _ in mesh_files:
        key = item.cls if item.cls != vocab.ROOM_CLASS else item.name
        materials[key] = _color(item)
    for key, rgb in materials.items():
        # two-sided, so a face wound the other way still reflects instead of rendering black
        lines.append(f'    <bsdf type="twosided" id={quoteattr("mat_" + key)}><bsdf type="diffuse">'
                     f'<rgb name="reflectance" value="{_v(rgb)}"/></bsdf></bsdf>')
    for item, rel in mesh_files:
        key = item.cls if item.cls != vocab.ROOM_CLASS else item.name
        lines += [f'    <shape type="ply" id={quoteattr(item.name)}>',
                  f'        <string name="filename" value={quoteattr(rel)}/>',
                  f'        <ref id={quoteattr("mat_" + key)}/>',
                  "    </shape>"]
    # Area light: a downward-facing rectangle (Mitsuba's rectangle spans [-1, 1]^2 at z = 0,
    # normal +Z) over 80 % of the room in each direction, 2 cm below the ceiling: a large, soft
    # source, like a luminous ceiling, avoids hard scallops on the walls.
    lines += ['    <shape type="rectangle" id="ceiling_light">',
              '        <transform name="to_world">',
              '            <rotate x="1" angle="180"/>',
              f'            <scale x="{0.4 * x:.6g}" y="{0.4 * y:.6g}" z="1"/>',
              f'            <translate x="{x / 2:.6g}" y="{y / 2:.6g}" z="{z - 0.02:.6g}"/>',
              "        </transform>",
              f'        <emitter type="area"><rgb name="radiance" '
              f'value="{_v([settings.light_radiance] * 3)}"/></emitter>',
              "    </shape>",
              f'    <emitter type="constant"><rgb name="radiance" '
              f'value="{_v([settings.fill_radiance] * 3)}"/></emitter>',
              "</scene>", ""]
    return "\n".join(lines)


def layout_to_mitsuba_xml(layout: Layout, path: str | Path, *, camera: Camera | None = None,
                          resolution: int = 256, settings: ExportSettings | None = None) -> Path:
    """Write ``path`` (scene XML) and its PLY meshes in ``<path stem>_meshes/`` beside it.

    Args:
        camera: the sensor; default the refinement camera for the room at ``resolution``.
    """
    settings = settings or ExportSettings()
    camera = camera or Camera.for_room(layout.room_size, resolution)
    path = Path(path)
    if path.suffix.lower() != ".xml":
        raise InputError(f"--xml {str(path)!r} must end in .xml")
    mesh_dir_name = f"{path.stem}_meshes"
    # the mesh folder is replaced first, then the XML that names its files
    with atomic_file(path) as xml, atomic_dir(path.parent / mesh_dir_name, overwrite=True,
                                               what="mesh folder") as mesh_dir:
        files = []
        for item in scene_meshes(layout, settings, closed=settings.closed_room):
            (mesh_dir / f"{item.name}.ply").write_bytes(
                item.mesh.export(file_type="ply", encoding="binary"))
            files.append((item, f"{mesh_dir_name}/{item.name}.ply"))
        xml.write_text(mitsuba_scene_xml(layout, files, camera, settings))
    return path


def render_rgb(xml_path: str | Path, *, spp: int | None = None, seed: int = 0) -> np.ndarray:
    """Path-trace an exported scene XML: (H, W, 3) float32 linear RGB (variant set by caller)."""
    import mitsuba as mi

    scene = mi.load_file(str(xml_path))
    image = mi.render(scene, spp=spp or 0, seed=seed) if spp else mi.render(scene, seed=seed)
    return np.asarray(image, dtype=np.float32)[..., :3]


def to_srgb8(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """(H, W, 3) linear RGB -> uint8 sRGB (clipped)."""
    v = np.clip(np.asarray(linear, np.float64) * exposure, 0.0, 1.0)
    srgb = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)
    return np.round(255 * srgb).astype(np.uint8)
