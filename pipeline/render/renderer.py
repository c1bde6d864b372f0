"""Differentiable rendering of layouts in Mitsuba 3: depth and semantics, gradients to torch.

Pipeline (one :class:`LayoutRenderer` per room and object list; it owns one Mitsuba scene)::

    LayoutParams (torch: centres (O,3), sizes (O,3), yaw (O,))
      -> vertex positions of the retrieved meshes (torch): scale, rotate by yaw, translate
      -> one merged furniture mesh + the room shell; every vertex carries its camera-space z and
         its class code (u, v)
      -> image (H, W, 3) = pixel-mean (z, u, v)          [_RenderFunction: torch <-> Dr.Jit]
      -> RenderedViews: depth (H,W) metres from the camera, semantics (C,H,W) soft class
         probabilities, labels (H,W) and instances (H,W) from a pixel-centre label pass.

How each part is computed, and why (measured; see
``bench/render.py`` and ``tests/test_render.py``):

* Primal image: Mitsuba's ``aov`` integrator with the ``position`` and ``uv`` AOVs (texture
  coordinates = class code), box filter. z is affine in position, so the pixel mean of z is
  exact; this is the same expected image as surfaces that emit (z, u, v), about 8x cheaper.
* Gradient, interior part: naive AD of that same aov pass (derivatives inside objects).
* Gradient, silhouettes and occlusion boundaries (``integrator="projective"``): every surface
  is an ``area`` emitter whose radiance is the ``mesh_attribute`` (z, u, v);
  ``prb_projective`` (or ``direct_projective``) with ``max_depth=1``, ``sppi=0`` and its
  continuous part switched off (``sppc=0``, the aov pass provides it) samples the primary
  silhouette edges. The sum matches central finite differences (tests/test_render.py). The
  ``"aov"`` integrator setting keeps only the interior part: the baseline.
* Depth: camera z times the pixel centre's ray length per unit z (distance from the camera).
* Semantics in the same image: a one-hot of 26 classes would need 9 RGB renders. Instead each
  class *present in the scene* gets a code on a circle in the (u, v) plane; a pixel's (u, v) is
  the coverage-weighted mean of the codes it sees, and the soft class map is
  ``softmax(-|uv - code_k|^2 / tau)``. On a circle the probability of a class increases
  monotonically as its coverage of a pixel grows (inscribed angles are at most 90 degrees), so
  the loss gradient at an edge pixel points the right way. Absent classes get probability 0.
* Speed: all furniture is one mesh; vertex positions and attributes are updated in place
  through ``mi.traverse`` parameters; kernels are compiled once per renderer.
* Contacts: each mesh is inset by ``contact_gap_m`` (1 mm) on every side: a box standing on the
  floor (or flush with a wall or a neighbour) would otherwise share its contact edge with that
  surface and lose its edge term (measured: dz gradient -6.7 vs -20.8 by finite differences).
* Several renders in one autograd graph: ``mi.render``'s custom op back-propagates with the
  scene as it is at backward time, wrong when the scene was re-rendered with other parameters
  in between. :class:`_RenderFunction` (a ``torch.autograd.Function``, used instead of
  ``dr.wrap`` for this reason) records the vertex state of each forward pass and restores it
  before its backward pass, so any number of renders may share one graph.

The Mitsuba variant is chosen by the caller (``mi.set_variant``) before a renderer is built; an
``*_ad_rgb`` variant is required (``llvm_ad_rgb`` on a CPU, ``cuda_ad_rgb`` on a GPU). Nothing
in this module selects a variant, and Mitsuba is imported only when a renderer is built.
"""
from __future__ import annotations

import math
import weakref
from typing import Sequence

import numpy as np
import torch

from ..data.layout import Layout
from ..errors import InputError
from ..graph import vocab
from .camera import Camera
from .meshes import CanonicalMesh, MeshLibrary, merge_meshes, room_shell
from .views import NUM_CLASSES, LayoutParams, RenderedViews, RenderSettings


# =========================================================================== the renderer
def _require_mitsuba():
    import drjit as dr
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError(
            "no Mitsuba variant is set; call mitsuba.set_variant('llvm_ad_rgb') (or "
            "'cuda_ad_rgb' on a GPU) before building a LayoutRenderer"
        )
    if "_ad_" not in variant or not variant.endswith("_rgb"):
        raise RuntimeError(
            f"the Mitsuba variant {variant!r} cannot be used: the renderer needs an "
            "autodiff RGB variant ('llvm_ad_rgb' or 'cuda_ad_rgb')"
        )
    return mi, dr


def class_codes(num: int) -> np.ndarray:
    """(num, 2) float64 codes on the circle of radius 0.5 around (0.5, 0.5): all in [0, 1]."""
    angles = 2 * math.pi * np.arange(num) / num
    return 0.5 + 0.5 * np.stack([np.cos(angles), np.sin(angles)], 1)


class LayoutRenderer:
    """Renders depth and semantics of O objects in a room, differentiably in their boxes.

    Args:
        room_size: (3,) room extent in metres.
        classes: O class names (the objects' classes, fixed for this renderer).
        camera: the camera.
        settings: :class:`RenderSettings`.
        meshes: optional O canonical meshes to use instead of retrieval.
        sizes: optional (O, 3) box sizes (metres) that drive mesh retrieval (the paper retrieves
            once, by the proportions of the generated boxes); without them each class's first
            variant is used.
        library: the :class:`MeshLibrary` (default: the committed ``scenes/meshes``).

    A renderer owns one Mitsuba scene; build one per room and object list and call it many
    times (parameters are updated in place, kernels are compiled once). The mesh choice is
    fixed at construction: retrieval is discrete and not part of the gradient.
    """

    def __init__(self, room_size: Sequence[float], classes: Sequence[str], camera: Camera,
                 settings: RenderSettings | None = None, meshes: Sequence[CanonicalMesh] | None = None,
                 sizes: np.ndarray | Sequence[Sequence[float]] | None = None,
                 library: MeshLibrary | None = None):
        mi, dr = _require_mitsuba()
        self.settings = settings if settings is not None else RenderSettings()
        self.camera = camera
        self.room_size = tuple(float(v) for v in room_size)
        if len(self.room_size) != 3 or not all(math.isfinite(v) and v > 0 for v in self.room_size):
            raise InputError(f"renderer: room_size must be three positive numbers, got {room_size!r}")
        self.classes = tuple(classes)
        if not self.classes:
            raise InputError("renderer: no objects to render; give at least one class")
        try:
            self.class_indices = np.array(
                [vocab.class_index(c, where=f"renderer: classes[{i}]") for i, c in enumerate(self.classes)],
                dtype=np.int64)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        self.variant = mi.variant()
        # Torch tensors handed to Dr.Jit must live where the variant computes.
        self._device = torch.device("cuda" if self.variant.startswith("cuda") else "cpu")

        # ---- meshes: retrieval, merge
        n = len(self.classes)
        if meshes is not None:
            if len(meshes) != n:
                raise InputError(f"renderer: got {len(meshes)} meshes for {n} objects")
            chosen = list(meshes)
        else:
            library = library if library is not None else MeshLibrary.load()
            if sizes is not None:
                sizes = np.asarray(sizes, dtype=np.float64)
                if sizes.shape != (n, 3):
                    raise InputError(f"renderer: sizes must be ({n}, 3), got {sizes.shape}")
            chosen = [library.retrieve(c, None if sizes is None else sizes[i])
                      for i, c in enumerate(self.classes)]
        self.meshes = tuple(chosen)
        verts, faces, v_owner, f_owner = merge_meshes([(m.vertices, m.faces) for m in chosen])
        self._canon = torch.tensor(verts, dtype=torch.float32)  # (V, 3) unit-box vertices
        self._v_owner = torch.tensor(v_owner)  # (V,) object of each vertex
        self._f_owner = f_owner  # (F,) object of each face, for labels

        # ---- class codes of the classes present (room shell = class 0 always present)
        self.present_classes = np.unique(np.concatenate([[0], self.class_indices]))  # (K,)
        codes = class_codes(len(self.present_classes))  # (K, 2)
        self._codes = torch.tensor(codes, dtype=torch.float32)
        slot = {int(c): k for k, c in enumerate(self.present_classes)}
        self._object_codes = self._codes[[slot[int(c)] for c in self.class_indices]]  # (O, 2)
        d2 = ((codes[:, None] - codes[None]) ** 2).sum(-1)
        self._tau = float(self.settings.semantic_temperature * d2[d2 > 0].min())

        # ---- camera quantities
        right, down, forward = camera.basis()
        self._origin = torch.tensor(camera.origin, dtype=torch.float32)
        self._forward = torch.tensor(forward, dtype=torch.float32)
        self._ray_scale = torch.tensor(camera.ray_length_per_z(), dtype=torch.float32)  # (H, W)

        # ---- the Mitsuba scene
        # Always closed (with a ceiling): every camera ray must hit a surface to have a depth.
        shell_v, shell_f = room_shell(self.room_size, ceiling=True)
        shell_z = (shell_v - np.asarray(camera.origin)) @ forward
        shell_attr = np.concatenate(
            [shell_z[:, None], np.repeat(codes[slot[0]][None], len(shell_v), 0)], 1)
        init_pos = self._vertex_positions(*self._reference_params()).numpy()
        self._scene = mi.load_dict(self._scene_dict(
            mi, (shell_v, shell_f, shell_attr), (init_pos, faces)))
        self._params = mi.traverse(self._scene)
        self._key_pos, self._key_attr = "furniture.vertex_positions", "furniture.vertex_color"
        self._params.keep([self._key_pos, self._key_attr])
        self._sensor = next(s for s in self._scene.sensors() if s.id() == "camera")
        self._label_sensor = next(s for s in self._scene.sensors() if s.id() == "label_camera")
        ids = np.array(dr.reinterpret_array(mi.UInt32, self._scene.shapes_dr()))
        names = [s.id() for s in self._scene.shapes()]
        self._furniture_id = int(ids[names.index("furniture")])
        # Primal images come from the cheap `aov` integrator: world position and texture
        # coordinates (= class code), box-filtered, are the same expected image as the emitters'
        # radiance and about 8x faster to render than the emitter path. Gradients = interior
        # (continuous) part by naive AD of that aov pass (cheap) + for "projective" the
        # silhouette part from the projective integrator with its continuous part off (sppc=0).
        aov = {"type": "aov", "aovs": "p:position,uv:uv"}
        self._primal_integrator = mi.load_dict(aov)
        self._interior_integrator = mi.load_dict(aov)  # own instance: see _RenderFunction
        self._silhouette_integrator = None
        if self.settings.integrator == "projective":
            self._silhouette_integrator = mi.load_dict(
                {"type": self.settings.projective_plugin, "max_depth": 1, "sppc": 0, "sppi": 0})
        self._label_integrator = mi.load_dict({"type": "aov", "aovs": "si:shape_index,pi:prim_index"})
        self._state = None  # the (positions, attributes) Dr.Jit arrays now in the scene

    # ----------------------------------------------------------------------- scene building
    def _reference_params(self):
        n = len(self.classes)
        size = torch.tensor([m.reference_size for m in self.meshes], dtype=torch.float32)
        center = torch.tensor(self.room_size, dtype=torch.float32).expand(n, 3) / 2
        return center, size, torch.zeros(n)

    def _scene_dict(self, mi, shell, furniture) -> dict:
        cam = self.camera
        s = self.settings

        def emitting_mesh(name, vertices, faces, attributes):
            # Radiance = the per-vertex attribute (z, code u, code v) for the projective
            # gradient pass; texture coordinates = the class code, for the `aov` primal pass.
            props = mi.Properties()
            props["emitter"] = mi.load_dict(
                {"type": "area", "radiance": {"type": "mesh_attribute", "name": "vertex_color"}})
            mesh = mi.Mesh(name, len(vertices), len(faces), props=props,
                           has_vertex_normals=False, has_vertex_texcoords=True)
            attributes = np.asarray(attributes, np.float32)
            mesh.add_attribute("vertex_color", 3, mi.Float(attributes.ravel()))
            p = mi.traverse(mesh)
            p["vertex_positions"] = mi.Float(np.asarray(vertices, np.float32).ravel())
            p["vertex_texcoords"] = mi.Float(np.ascontiguousarray(attributes[:, 1:3]).ravel())
            p["faces"] = mi.UInt32(np.asarray(faces, np.uint32).ravel())
            p.update()
            return mesh

        def sensor(sampler, border):
            return {
                "type": "perspective", "fov": cam.fov_deg, "fov_axis": "x",
                "near_clip": s.near_clip_m, "far_clip": 1000.0,
                "to_world": mi.ScalarTransform4f().look_at(
                    origin=list(cam.origin), target=list(cam.target), up=list(cam.up)),
                "film": {"type": "hdrfilm", "width": cam.width, "height": cam.height,
                         "rfilter": {"type": "box"}, "sample_border": border,
                         "pixel_format": "rgb", "component_format": "float32"},
                "sampler": sampler,
            }

        fv, ff = furniture
        attr = np.concatenate([np.zeros((len(fv), 1)), self._object_codes[self._v_owner].numpy()], 1)
        return {
            "type": "scene",
            # A box filter keeps pixels independent (the default Gaussian blends labels);
            # sampling the border gives objects crossing the image edge their edge terms.
            "camera": sensor({"type": s.sampler, "sample_count": s.spp}, True),
            # Labels: one sample at each pixel centre (stratified, no jitter, 1 spp).
            "label_camera": sensor({"type": "stratified", "sample_count": 1, "jitter": False}, False),
            "room": emitting_mesh("room", *shell),
            "furniture": emitting_mesh("furniture", fv, ff, attr),
        }

    # -------------------------------------------------------------------------- geometry
    def _vertex_positions(self, centers, sizes, yaw) -> torch.Tensor:
        """(V, 3) world positions of the merged furniture mesh (differentiable)."""
        s = self.settings
        eff = sizes.clamp_min(s.min_size_m) - 2 * s.contact_gap_m  # (O, 3) inset boxes
        local = self._canon.to(sizes) * eff[self._v_owner.to(sizes.device)]  # (V, 3)
        c, sn = torch.cos(yaw), torch.sin(yaw)  # (O,)
        owner = self._v_owner.to(sizes.device)
        c, sn = c[owner], sn[owner]
        x = c * local[:, 0] - sn * local[:, 1]
        y = sn * local[:, 0] + c * local[:, 1]
        return torch.stack([x, y, local[:, 2]], 1) + centers[owner]

    def vertex_state(self, params: LayoutParams) -> tuple[torch.Tensor, torch.Tensor]:
        """Vertex positions (V, 3) and emitter attributes (V, 3) = (camera z, code u, code v)."""
        if params.num_objects != len(self.classes):
            raise InputError(
                f"renderer: params hold {params.num_objects} objects, the renderer {len(self.classes)}"
            )
        pos = self._vertex_positions(params.centers.float(), params.sizes.float(), params.yaw.float())
        z = (pos - self._origin.to(pos)) @ self._forward.to(pos)  # (V,)
        codes = self._object_codes.to(pos)[self._v_owner.to(pos.device)]  # (V, 2)
        return pos, torch.cat([z[:, None], codes], 1)

    # --------------------------------------------------------------------------- render
    def __call__(self, params: LayoutParams, seed: int | None = None, *,
                 labels: bool = True) -> RenderedViews:
        """Render; gradients flow from depth and semantics to ``params`` (torch autograd).

        Args:
            params: the O boxes (any float dtype; outputs follow its device).
            seed: sample pattern (default ``settings.seed``); same seed, same image. Pass a
                different seed per optimisation step to decorrelate the noise.
            labels: also render the hard class / instance labels (a cheap extra 1-spp pass);
                with ``False`` the views' ``labels`` and ``instances`` are None.

        Any number of renders (of this or other renderers) may share one autograd graph.
        """
        import mitsuba as mi

        if mi.variant() != self.variant:
            raise RuntimeError(
                f"this renderer was built under Mitsuba variant {self.variant!r} but "
                f"{mi.variant()!r} is now set; build a new renderer or switch back"
            )
        seed = self.settings.seed if seed is None else int(seed)
        if seed < 0:
            raise ValueError(f"renderer: seed must be >= 0, got {seed}")
        out_device = params.centers.device
        pos, attr = self.vertex_state(params)
        pos, attr = pos.to(self._device), attr.to(self._device)
        image = _RenderFunction.apply(pos.reshape(-1), attr.reshape(-1), self, seed)  # (H, W, 3)
        lab = inst = None
        if labels:
            lab, inst = (t.to(out_device) for t in self._labels(seed))
        return self._views(image.to(out_device), lab, inst)

    def soft_semantics(self, radiance: torch.Tensor, temperature: float | None = None
                       ) -> torch.Tensor:
        """(C, H, W) soft class probabilities of a render's radiance (H, W, 3) at a softmax
        temperature (a fraction of the smallest squared code distance, as
        ``RenderSettings.semantic_temperature``; None = this renderer's)."""
        tau = self._tau if temperature is None else float(temperature) * self._tau / \
            self.settings.semantic_temperature
        h, w = radiance.shape[:2]
        uv = radiance[..., 1:3].reshape(h * w, 2)  # (H W, 2)
        # softmax_k(-|uv - c_k|^2 / tau): |uv|^2 is common to all k and cancels, leaving a
        # (K, 2) x (2, H W) product. Classes first: torch's softmax over a leading dimension is
        # about 20x faster than over a short last one (0.16 vs 3.1 ms at 128^2, K = 10).
        codes = self._codes.to(radiance)  # (K, 2)
        logits = (2 / tau) * (codes @ uv.T) - (codes ** 2).sum(-1, keepdim=True) / tau  # (K, HW)
        probs = torch.softmax(logits, dim=0).reshape(-1, h, w)  # (K, H, W)
        present = torch.as_tensor(self.present_classes, device=radiance.device)
        semantics = torch.zeros(NUM_CLASSES, h, w, dtype=radiance.dtype, device=radiance.device)
        return semantics.index_copy(0, present, probs)

    def _views(self, image, labels, instances) -> RenderedViews:
        depth = image[..., 0] * self._ray_scale.to(image)  # z -> distance from the camera
        return RenderedViews(depth=depth, semantics=self.soft_semantics(image), labels=labels,
                             instances=instances, camera=self.camera, radiance=image[..., :3])

    def _apply_state(self, pos_dr, attr_dr) -> None:
        """Put vertex positions and emitter attributes (flat Dr.Jit arrays) into the scene."""
        self._params[self._key_pos] = pos_dr
        self._params[self._key_attr] = attr_dr
        self._params.update()
        self._state = (pos_dr, attr_dr)

    def _zuv(self, raw: torch.Tensor) -> torch.Tensor:
        """(H, W, 5) aov pass (position xyz, u, v) -> (H, W, 3) (camera z, u, v)."""
        z = (raw[..., :3] - self._origin.to(raw)) @ self._forward.to(raw)
        return torch.cat([z[..., None], raw[..., 3:5]], -1)

    def _labels(self, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Class and instance labels at pixel centres, for the scene as it is now."""
        import drjit as dr

        with dr.suspend_grad():
            img = self._label_integrator.render(self._scene, self._label_sensor, seed=seed, spp=1)
            arr = np.array(img)  # (H, W, 2): shape registry id, primitive index
        shape_id = np.rint(arr[..., 0]).astype(np.int64)
        prim = np.rint(arr[..., 1]).astype(np.int64)
        hit = shape_id == self._furniture_id
        obj = np.where(hit, self._f_owner[np.clip(prim, 0, len(self._f_owner) - 1)], -1)
        labels = np.where(hit, self.class_indices[np.maximum(obj, 0)], 0)
        return torch.from_numpy(labels), torch.from_numpy(obj + 1)

    @staticmethod
    def seed_grad(seed: int) -> int:
        """The seed of the gradient pass: decorrelated from (and never equal to) the primal's."""
        return (seed * 2654435761 + 0x9E3779B9) % (2 ** 32 - 1) + 1


class _RenderFunction(torch.autograd.Function):
    """One render as a torch op: ``(positions (3V,), attributes (3V,)) -> image (H, W, 3)``.

    Forward renders the primal image; backward restores *that* forward's scene state if another
    render changed it since, then calls the interior and silhouette integrators'
    ``render_backward`` (what ``mi.render``'s custom op does, minus its reliance on the scene
    state at backward time).
    """

    @staticmethod
    def forward(ctx, pos: torch.Tensor, attr: torch.Tensor, renderer: "LayoutRenderer", seed: int):
        import drjit as dr
        import mitsuba as mi

        pos_dr = mi.Float(pos.detach().contiguous())
        attr_dr = mi.Float(attr.detach().contiguous())
        if ctx.needs_input_grad[0] or ctx.needs_input_grad[1]:
            dr.enable_grad(pos_dr, attr_dr)
        renderer._apply_state(pos_dr, attr_dr)
        with dr.suspend_grad():
            raw = renderer._primal_integrator.render(
                renderer._scene, renderer._sensor, seed=seed, spp=renderer.settings.spp,
                develop=True, evaluate=True)
            image = renderer._zuv(raw.torch())
        # A weak reference: the autograd graph must not keep the Mitsuba scene alive (graphs
        # that outlive Dr.Jit at interpreter exit abort the process otherwise).
        ctx.renderer = weakref.ref(renderer)
        ctx.seed = seed
        ctx.state = renderer._state
        return image

    @staticmethod
    def backward(ctx, grad_image: torch.Tensor):
        import drjit as dr
        import mitsuba as mi

        r = ctx.renderer()
        if r is None:
            raise RuntimeError("the LayoutRenderer of this render was deleted before backward()")
        pos_dr, attr_dr = ctx.state
        if r._state is not ctx.state:  # another render ran since this one: restore its scene
            r._apply_state(pos_dr, attr_dr)
        dr.clear_grad(pos_dr)
        dr.clear_grad(attr_dr)
        grad_image = grad_image.to(torch.float32).contiguous()  # (H, W, 3): d/d(z, u, v)
        seed_grad = LayoutRenderer.seed_grad(ctx.seed)
        # Interior: the aov pass outputs (position xyz, u, v); z = (position - origin) . forward.
        fwd = r._forward.to(grad_image)
        grad_aov = torch.cat([grad_image[..., :1] * fwd, grad_image[..., 1:3]], -1)
        r._interior_integrator.render_backward(
            r._scene, r._params, mi.TensorXf(grad_aov.contiguous()), r._sensor,
            seed=seed_grad, spp=r.settings.spp)
        # Silhouettes and occlusion boundaries (edge sampling of the emitters' radiance).
        if r._silhouette_integrator is not None:
            primary_silhouette_backward(
                r._silhouette_integrator, r._scene, r._sensor, mi.TensorXf(grad_image),
                seed=seed_grad ^ 0x5BD1E995, spp=r.settings.silhouette_spp or r.settings.spp)
        g_pos = dr.grad(pos_dr).torch().clone()
        g_attr = dr.grad(attr_dr).torch().clone()
        return g_pos, g_attr, None, None


def primary_silhouette_backward(integrator, scene, sensor, grad_image, seed: int, spp: int) -> None:
    """Back-propagate ``grad_image`` (a (H, W, 3) ``mi.TensorXf``) through the primarily
    visible silhouette term of a projective integrator, into the scene's parameters.

    The same estimator, with the same samples, as ``integrator.render_backward`` with
    ``sppc = sppi = 0`` (tests/test_render.py compares them to float precision), in one pass
    instead of two: Mitsuba splats the edge samples into a film to build an image whose primal
    value nobody uses, which launches the whole edge-sampling kernel once for that image and
    again for the AD traversal (two kernels of about 14 ms each at 128^2 spp 4). Here each edge
    sample looks up the incoming gradient of the pixel it lands in (box filter: one pixel) and
    the per-sample scalar ``<grad, Delta L> J / (pdf spp)`` weights the attached boundary motion,
    so one kernel does it.
    """
    import drjit as dr
    import mitsuba as mi

    proj = integrator.proj_detail
    with dr.suspend_grad():
        proj.init_primarily_visible_silhouette(scene, sensor)
    sampler, spp = integrator.prepare(sensor, 0xFFFFFFFF ^ seed, spp, integrator.aov_names())
    width, height = sensor.film().crop_size()
    with dr.suspend_grad():
        centre = sensor.world_transform() @ mi.Point3f(0)
        ss = proj.sample_primarily_visible_silhouette(scene, centre, sampler.next_2d(), True)
        active = ss.is_valid() & (ss.pdf > 0)
        jacobian = proj.sensor_jacobian(sensor, ss)
        delta, _ = proj.eval_primary_silhouette_radiance_difference(
            scene, sampler, ss, sensor, active=active)
        active &= dr.any(delta != 0)
        it = dr.zeros(mi.Interaction3f)
        it.p = ss.p
        ds, _ = sensor.sample_direction(it, mi.Point2f(0))
        pixel = mi.Point2i(dr.floor(ds.uv))
        active &= (pixel.x >= 0) & (pixel.y >= 0) & (pixel.x < width) & (pixel.y < height)
        grad = dr.gather(mi.Color3f, grad_image.array, mi.UInt32(pixel.y * width + pixel.x), active)
        weight = dr.select(active, dr.dot(grad, mi.Color3f(delta)) * jacobian
                           * dr.rcp(ss.pdf) / spp, 0.0)
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.p, si.prim_index, si.uv = ss.p, ss.prim_index, ss.uv
    motion = dr.dot(ss.shape.differential_motion(dr.detach(si), active), ss.n)  # attached
    dr.backward_from(motion * weight)


def objects_around_camera(layout: Layout, camera: Camera, clearance_m: float = 0.0
                          ) -> list[int]:
    """Indices of the objects whose (rotated) box contains the camera's eye: their inside is all
    that camera sees (e.g. a wardrobe against the near wall in front of the default camera).

    With ``clearance_m`` > 0 an object also counts when the eye, at a height within its box's,
    is less than that far from its footprint in plan: an object a few centimetres in front of
    the lens (a TV's back, a wardrobe standing just off the wall) fills the image as well."""
    from ..data.layout import footprint_corners

    eye = np.asarray(camera.origin)
    corners = footprint_corners(layout.boxes, layout.angle_bins)  # (O, 4, 2)
    out = []
    for i, (box, quad) in enumerate(zip(layout.boxes, corners)):
        if not box[2] <= eye[2] <= box[5]:
            continue
        edges = np.roll(quad, -1, 0) - quad  # counter-clockwise: inside = left of every edge
        rel = eye[:2] - quad
        cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
        if np.all(cross >= 0):
            out.append(i)
            continue
        if clearance_m > 0:
            t = np.clip((rel * edges).sum(1) / np.maximum((edges ** 2).sum(1), 1e-12), 0, 1)
            gap = np.linalg.norm(rel - t[:, None] * edges, axis=1).min()  # eye to the outline
            if gap < clearance_m:
                out.append(i)
    return out


def render_layout(layout: Layout, camera: Camera | None = None,
                  settings: RenderSettings | None = None, *,
                  library: MeshLibrary | None = None) -> RenderedViews:
    """Render a layout (no gradients): meshes retrieved by its box proportions, the default
    camera of its room unless one is given."""
    camera = camera if camera is not None else Camera.for_room(layout.room_size)
    renderer = LayoutRenderer(layout.room_size, layout.classes, camera, settings,
                              sizes=layout.boxes[:, 3:] - layout.boxes[:, :3], library=library)
    with torch.no_grad():
        return renderer(LayoutParams.from_layout(layout))
