"""One Mitsuba scene for several candidate layouts of the same objects (refinement attempts).

Every live Mitsuba scene makes every render slower: Dr.Jit dispatches ray-shape calls over all
registered shapes, not only the rendered scene's. Measured at 128 x 128, spp 4, 15 objects:
one scene alone 46 ms per render backward; the same scene with three other scenes alive
79 ms; four scenes rendered in turn, as one renderer per attempt does, 100-160 ms.

:class:`AttemptsRenderer` therefore holds the A attempts' meshes (each attempt's retrieved by
its own starting proportions, as the paper does) in one merged furniture mesh of one scene.
Rendering attempt ``a`` places its objects' vertices and collapses every other attempt's
vertices onto one point below the floor: zero-area triangles that no ray hits and no
silhouette edge sample can land on. :meth:`attempt` returns a per-attempt view with the
ordinary renderer call ``view(params (O boxes), seed=...) -> RenderedViews``; gradients flow
to the attempt's params only. One compiled kernel serves every attempt.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from ..errors import InputError
from .camera import Camera
from .meshes import MeshLibrary
from .renderer import LayoutRenderer, _RenderFunction
from .views import LayoutParams, RenderedViews, RenderSettings


class AttemptsRenderer(LayoutRenderer):
    """A :class:`LayoutRenderer` of ``attempts`` copies of the same O objects.

    Args:
        room_size, classes (O names), camera, settings, library: as :class:`LayoutRenderer`.
        sizes: (A, O, 3) metres: attempt a's meshes are retrieved by ``sizes[a]``.
    """

    def __init__(self, room_size: Sequence[float], classes: Sequence[str], camera: Camera,
                 settings: RenderSettings | None = None, *, sizes, library: MeshLibrary | None = None,
                 extra_cameras: Sequence[Camera] = ()):
        sizes = np.asarray(sizes, dtype=np.float64)
        o = len(classes)
        if sizes.ndim != 3 or sizes.shape[1:] != (o, 3) or sizes.shape[0] < 1:
            raise InputError(f"attempts renderer: sizes must be (A, {o}, 3), got {sizes.shape}")
        self.num_attempts, self.num_objects = int(sizes.shape[0]), o
        # The same view at other image sizes (a coarse phase), as further sensors of the one
        # scene: a second scene would slow every render (see the module docstring).
        self._cameras = {(camera.width, camera.height): camera}
        for cam in extra_cameras:
            self._cameras.setdefault((cam.width, cam.height), cam)
        super().__init__(room_size, list(classes) * self.num_attempts, camera, settings,
                         sizes=sizes.reshape(-1, 3), library=library)
        self._sensors = {}
        for key in self._cameras:
            name = "" if key == (camera.width, camera.height) else f"_{key[0]}x{key[1]}"
            self._sensors[key] = tuple(next(s for s in self._scene.sensors() if s.id() == n)
                                       for n in (f"camera{name}", f"label_camera{name}"))
        owner = self._v_owner.numpy()
        starts = np.searchsorted(owner, np.arange(self.num_attempts + 1) * o)
        self._vertex_ranges = [(int(starts[a]), int(starts[a + 1])) for a in range(self.num_attempts)]
        # Where the other attempts' vertices wait: below the floor, outside the closed shell.
        self._parking = torch.tensor([self.room_size[0] / 2, self.room_size[1] / 2, -1.0],
                                     dtype=torch.float32)

    def _scene_dict(self, mi, shell, furniture) -> dict:
        scene = super()._scene_dict(mi, shell, furniture)
        main = (self.camera.width, self.camera.height)
        for (w, h) in getattr(self, "_cameras", {}):
            if (w, h) == main:
                continue
            for name in ("camera", "label_camera"):
                sensor = dict(scene[name])
                sensor["film"] = dict(sensor["film"], width=w, height=h)
                scene[f"{name}_{w}x{h}"] = sensor
        return scene

    def set_resolution(self, width: int, height: int) -> None:
        """Render at another of the image sizes given at construction (the same view)."""
        key = (int(width), int(height))
        if key not in self._sensors:
            raise InputError(f"attempts renderer: no sensor of {width} x {height}; it has "
                             f"{sorted(self._sensors)}")
        self.camera = self._cameras[key]
        self._sensor, self._label_sensor = self._sensors[key]
        self._ray_scale = torch.tensor(self.camera.ray_length_per_z(), dtype=torch.float32)

    def use_resolution(self, longer_side: int) -> None:
        """Render with the sensor whose longer image side is ``longer_side`` pixels."""
        match = [k for k in self._sensors if max(k) == int(longer_side)]
        if not match:
            raise InputError(f"attempts renderer: no sensor with a {longer_side}-pixel side; it "
                             f"has {sorted(self._sensors)}")
        self.set_resolution(*match[0])

    def attempt(self, a: int) -> "AttemptView":
        """The renderer of attempt ``a`` (an ordinary ``renderer(params, seed=)`` callable)."""
        if not 0 <= a < self.num_attempts:
            raise IndexError(f"attempt {a} of {self.num_attempts}")
        return AttemptView(self, a)

    def render_attempt(self, a: int, params: LayoutParams, seed: int | None = None, *,
                       labels: bool = True) -> RenderedViews:
        """Render attempt ``a``'s O boxes (gradients to ``params``)."""
        import mitsuba as mi

        if mi.variant() != self.variant:
            raise RuntimeError(f"this renderer was built under Mitsuba variant {self.variant!r} "
                               f"but {mi.variant()!r} is now set")
        if params.num_objects != self.num_objects:
            raise InputError(f"renderer: params hold {params.num_objects} objects, each attempt "
                             f"{self.num_objects}")
        seed = self.settings.seed if seed is None else int(seed)
        if seed < 0:
            raise ValueError(f"renderer: seed must be >= 0, got {seed}")
        out_device = params.centers.device
        lo, hi = self._vertex_ranges[a]
        first = a * self.num_objects
        owner = self._v_owner[lo:hi] - first  # (V_a,) object of each of the attempt's vertices
        pos_a = self._positions(self._canon[lo:hi], owner, params.centers.float(),
                                params.sizes.float(), params.yaw.float())  # (V_a, 3)
        pos = self._parking.to(pos_a).expand(self._canon.shape[0], 3)
        pos = torch.cat([pos[:lo], pos_a, pos[hi:]], 0)  # (V, 3)
        z = (pos - self._origin.to(pos)) @ self._forward.to(pos)  # (V,)
        codes = self._object_codes.to(pos)[self._v_owner.to(pos.device)]  # (V, 2)
        attr = torch.cat([z[:, None], codes], 1)
        pos, attr = pos.to(self._device), attr.to(self._device)
        image = _RenderFunction.apply(pos.reshape(-1), attr.reshape(-1), self, seed)  # (H, W, 3)
        lab = inst = None
        if labels:
            lab, inst = self._labels(seed)
            inst = torch.where(inst > 0, inst - first, inst)  # object index + 1 within the attempt
            lab, inst = lab.to(out_device), inst.to(out_device)
        return self._views(image.to(out_device), lab, inst)

    def _positions(self, canon, owner, centers, sizes, yaw) -> torch.Tensor:
        """World positions of vertices ``canon`` (V', 3) owned by objects ``owner`` (V',)."""
        s = self.settings
        owner = owner.to(sizes.device)
        eff = sizes.clamp_min(s.min_size_m) - 2 * s.contact_gap_m  # (O, 3) inset boxes
        local = canon.to(sizes) * eff[owner]
        c, sn = torch.cos(yaw)[owner], torch.sin(yaw)[owner]
        x = c * local[:, 0] - sn * local[:, 1]
        y = sn * local[:, 0] + c * local[:, 1]
        return torch.stack([x, y, local[:, 2]], 1) + centers[owner]


class AttemptView:
    """Attempt ``a`` of an :class:`AttemptsRenderer`, called like a LayoutRenderer."""

    def __init__(self, renderer: AttemptsRenderer, a: int):
        self.renderer, self.index = renderer, a
        self.meshes = renderer.meshes[a * renderer.num_objects:(a + 1) * renderer.num_objects]

    def __call__(self, params: LayoutParams, seed: int | None = None, *,
                 labels: bool = True) -> RenderedViews:
        return self.renderer.render_attempt(self.index, params, seed, labels=labels)

    def soft_semantics(self, radiance, temperature=None):
        return self.renderer.soft_semantics(radiance, temperature)
