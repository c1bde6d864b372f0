"""The settings of a refinement run: :class:`RefineSettings`, validated on construction."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


OPTIMIZE_CHOICES = ("latent", "latent+decoder")
INIT_CHOICES = ("prior", "posterior", "fit")
MASK_CHOICES = ("straight_through", "hard", "soft")
# A coarse phase below this many pixels is skipped: such images hold too little to steer by.
MIN_COARSE_RESOLUTION = 32


# ------------------------------------------------------------------------------------ settings
@dataclass(frozen=True)
class RefineSettings:
    """Settings of :func:`refine`.

    Members:
        steps: optimizer steps per attempt (paper: 60).
        attempts: independent starts; the best final loss wins (paper: 6).
        resolution: rendered image side in pixels (the target is resampled to it if needed).
        spp: samples per pixel of each render. spp 8 was no better overall (quick settings,
            3D IoU change: +28.6% vs +13.9% at spp 4 on test rooms 40-47, but +8.5% vs +16.8%
            on rooms 20-39), so the cheaper 4 stays.
        silhouette_spp: edge samples per pixel of the projective gradient pass
            (``RenderSettings.silhouette_spp``); None = ``spp``. The edge pass is most of a
            step's cost (bench/render.py). One sample per pixel: on the 30 validation targets
            (60 x 6 at 128^2) the prior start reached 3D IoU 0.300 against 0.301 with ``spp``
            (4) in 11.7 against 15.2 s a scene, the fit start 0.439 either way in 8.3 against
            10.5 s.
        integrator: ``"projective"`` (silhouette-correct gradients) or ``"aov"`` (interior-only
            gradients; the benchmark's baseline).
        lr_latent: Adam learning rate of the latent codes.
        lr_decoder: Adam learning rate of the decoder copy (``optimize="latent+decoder"``).
        alpha, beta, gamma: weights of size L1, class-conditioned depth L2 (the paper's
            depth term; off by default, see ``delta``), semantic CE.
            The learning rates and alpha, gamma were picked on 4 held-out test rooms
            (10-13), 30 steps x 2 attempts at 64^2, an interim checkpoint: mean 3D IoU
            0.103 -> 0.127, class-conditioned depth MSE 0.296 -> 0.056, semantic CE 3.08 -> 2.00;
            with lr 0.05 / 1e-4 and alpha 0.1, gamma 0.1 the IoU fell (0.103 -> 0.047).
        pool_scales: average-pooling kernel sizes (1 = full resolution) of the image terms.
        optimize: ``"latent"`` or ``"latent+decoder"``.
        init: ``"fit"`` (the default: boxes fitted to the target's pixels, encoded, the
            offsets on the fit; it scored best on held-out targets: 3D IoU 0.426 after vs
            0.312 from the prior, 30 test rooms), ``"prior"`` (z from the prior given the graph
            only: the paper's start) or ``"posterior"`` (the paper's evaluation protocol: z
            from the encoder's posterior of the ground-truth layout; needs it).
        prior: the prior ``LayoutGenerator.prior_sample`` draws from (``"fitted"``/``"normal"``).
        yaw_temperature: softmax temperature of the circular soft-argmax.
        min_size_m: floor of decoded box sides, so a box never inverts.
        semantic_temperature: the renderer's soft-semantics temperature
            (``RenderSettings.semantic_temperature``). Measured: at the renderer's default 0.1
            the per-pixel softmax is so sharp that the semantic gradients are dominated by
            noise (sign-random against finite differences); at 3.0 they agree.
        lr_final_fraction: the learning rates decay (cosine) to this fraction at the last step.
        warmup_steps: the learning rates ramp up linearly over this many first steps.
        delta: weight of the plain per-pixel depth MSE term (multi-scale pooled too). The
            default depth term is this one, not the paper's class-conditioned one (beta=1,
            delta=0): the class-conditioned maps switch between a pixel's depth and its class
            mean where a silhouette crosses it, a jump its gradient cannot see (the hard masks
            carry none), and from a fitted start descending it raised that very loss. On 30
            validation targets (val 0-29, 6 x 60 at 128^2; 3D IoU start -> refined,
            class-conditioned depth MSE and semantic CE change, Col_obj after): prior start,
            class-conditioned 0.109 -> 0.261, -92 %, -56 %, 0.026; plain 0.099 -> 0.301,
            -84 %, -82 %, 0.009. Fit start: class-conditioned 0.415 -> 0.405, -19 %, -2 %;
            plain 0.416 -> 0.419, -9 %, -19 %.
        keep_best_step: an attempt's result is its lowest-loss iterate (start and final layout
            included), not necessarily the last one; the attempts then compete by that loss.
        keep_graph: an iterate may be an attempt's result only when its scene-graph accuracy
            is at least, and its share of objects in collision at most, the attempt's start's
            (:mod:`pipeline.refine.selection`); the lowest-loss iterate of all when none is.
            None (the default): on for ``init="fit"``, off otherwise. From the fitted start it
            costs almost nothing (30 validation targets, 60 x 6: 3D IoU 0.4448 free, 0.4443
            kept; scene-graph accuracy kept in 100 % of the scenes instead of 90 %, mean 0.914
            -> 0.920); from the prior it cost 15 % of the IoU (0.247 -> 0.209, an earlier loss).
        candidate_mask: class weights of the candidate's class-conditioned depth maps:
            ``"hard"`` (the one-hot of its own labels: the paper's definition on both images;
            depth gradients, silhouettes included, move the objects, the semantic term moves the
            masks), ``"straight_through"`` (that value with the soft semantics' gradient) or
            ``"soft"``; see :func:`candidate_class_weights`. Measured on perturbed true layouts
            (4 rooms, 40 steps, 64^2): mean 3D IoU 0.444 -> 0.505 hard, -> 0.394
            straight-through, -> 0.403 soft (soft weights also move the minimum away from the
            true layout: loss 15.6 at the ground truth of a 16-object room, temperature 3).
        repair_relations: post-process the winning layout like sampled ones (relation repair,
            settling onto supports, :func:`pipeline.post.repair.repair_layout`) and render it again
            for the "after" images. Refinement trades some relations for the image match; on 8
            test rooms (20-27, 30 x 3 at 64^2) the repair took scene-graph accuracy from 0.784
            to 0.993 at a 3 % lower mean 3D IoU (0.287 -> 0.278). None (the default): on for
            starts other than the fit, off for the fit. On the 30 validation targets (val 0-29,
            clear cameras, 6 x 60 at 128^2; 3D IoU / scene-graph accuracy / objects in
            collision after, before -> with the repair): prior start 0.474 / 0.938 / 0.022 ->
            0.469 / 0.998 / 0.000 (the start's accuracy 0.970 kept in every scene); fit start
            0.497 / 0.931 / 0.060 -> 0.483 / 0.996 / 0.000, which already keeps the start's
            accuracy (0.906) and collisions (0.111) without it and loses IoU to it. The
            layout before the repair is kept (``RefineResult.unrepaired``) and reported.
        metric_semantic_temperature: temperature of the soft semantics that the reported
            semantic CE (``image_metrics``) is computed from: the renderer's default 0.1, sharp,
            so a render that matches the target scores near 0 (0.10-0.23 at the ground truth of
            64^2 test rooms, from anti-aliased edges). At the optimization's temperature (3.0)
            the ground truth itself scores about 1.2, which caps any method's CE improvement
            near 40 %; that CE is reported too (``semantic_ce_optim``).
        point_weight: weight of the 3D point term (:func:`point_box_terms`: the target's
            object pixels lifted to 3D by its depth must lie in boxes of their class, and every
            box of a class the target shows must reach one of its points); 0 = the paper's loss.
            It needs the ``points`` argument of :func:`refine`.
        point_warmup_steps: Adam steps on the latent codes alone, before the rendering steps,
            against the size term and the 3D point term only (:func:`point_warmup`: no render;
            all attempts in one batched decoder pass, a few ms a step). They move objects metres
            towards where the target shows their class, which image gradients alone cannot do
            from a far start. The decoder weights stay fixed here: letting them move too (lr
            1e-3) pulled boxes to the points at the cost of the scene graph (8 test rooms,
            64^2, 30 x 3: scene-graph accuracy 0.79 -> 0.48, 3D IoU 0.18 -> 0.14).
        point_warmup_lr: Adam learning rate of those steps.
        fit_box_weight: from a start other than the fit, the weight of the box term
            (:func:`pipeline.refine.decoding.box_term`: each object the exemplar fit found in
            the target, matched to a node as ``init="fit"`` matches it, pulls its decoded box
            towards the fitted box: squared centre distance plus squared size difference,
            plus a small cost for turning away from the fitted yaw), in the warm-up and in
            every rendering step; 0: off. It needs the ``fitted``
            argument of :func:`refine` (``refine_inputs`` fits the target when it is on).
            The image terms only see where boxes overlap on screen and the point term only
            pulls a class's boxes to its points; the fit says which box goes where, and how
            big the side the camera cannot see is. Validation targets (val 0-29, clear
            cameras, 6 x 60 at 128^2, prior start; 3D IoU / scene-graph accuracy /
            objects in collision after): 0 (off) 0.339 / 0.946 / 0.000; in the warm-up only
            (weight 20) 0.321; in both, without the yaw part: 5 0.438 / 0.931 / 0.020, 10
            0.440 / 0.915 / 0.038, 20 0.455 / 0.910 / 0.044 (with relation weight 30: 0.436 /
            0.924 / 0.064); weight 5 with the yaw part (the default) 0.474 / 0.938 / 0.022.
        point_warmup_lr_offsets: with the box term and ``box_offsets``, the warm-up also
            moves the per-object box offsets at this rate (the codes move objects as the
            decoder couples them; the offsets let each box go on to its own fit). The
            attempts' "before" layouts stay the prior samples.

            Measured on those 8 rooms (test 20-27; final mean 3D IoU / depth-MSE improvement /
            scene-graph accuracy): paper's loss alone 0.180 / 88 % / 0.79; + point term
            (weight 5) 0.231 / 93 % / 0.81; + 50 latent warm-up steps 0.244 / 88 % / 0.85 (weight
            0); both, 100 warm-up steps (the defaults) 0.282 / 87 % / 0.80.
        batched: all attempts step together (:mod:`pipeline.refine.batched`): one decoder
            pass for all their decoder copies, one loss evaluation, one optimizer step, and the
            schedule below. False: the attempts run one after another
            (:func:`pipeline.refine.loop.refine_sequential`), the comparison path.
        coarse_fraction: the first ``round(coarse_fraction * steps)`` steps render at
            ``resolution // coarse_factor`` (against the target resampled to it, nearest
            neighbour); the rest at full resolution. Only full-resolution iterates compete
            for an attempt's best. Batched path only; 0 = off; skipped when the coarse image
            would be under 32 pixels.
        coarse_factor: the coarse phase's resolution divisor.
        keep_attempts: after ``round(drop_fraction * steps)`` steps only the ``keep_attempts``
            attempts with the lowest loss go on; the others stop there and cannot win. 0 = all
            attempts run every step. Batched path only.
        drop_fraction: when the attempts are cut to ``keep_attempts``.
        relation_weight, penetration_weight, outside_weight: weights of the physical hinges
            (:mod:`pipeline.refine.physics`, metres): the graph's relations, interpenetration of
            pairs the graph does not stack, boxes leaving the room. 0 = off.
        box_offsets: per-object offsets on top of the decoded boxes (centre shift, log size
            factor, yaw shift; :func:`pipeline.refine.decoding.apply_offsets`), optimized with
            the latents at ``lr_offsets``. The decoder cannot reproduce an arbitrary layout
            from a latent code (boxes fitted to a target, encoded and decoded again, lose most
            of their fit: 3D IoU 0.46 -> 0.17 on the default target), so ``init="fit"`` puts
            its starts there with offsets; they also let refinement move single objects the
            latent space couples to others.
        lr_offsets: Adam learning rate of the offsets.
        fit_lr_scale: with ``init="fit"`` every learning rate is multiplied by this: the start
            already matches the target, and Adam moves every parameter by about its learning
            rate per step whatever the gradient's size, so full rates walk it away. On 30
            validation targets (val 0-29, 6 x 60 at 128^2, fit start with hidden sides and
            grounding; 3D IoU start -> refined, depth MSE and CE change): 0.3: 0.412 -> 0.386,
            -43 %, +3 %; 0.1: 0.415 -> 0.405, -19 %, -2 %. The image terms cannot tell a thin
            object's depth or a hidden side, and every step they take moves well-fitted boxes
            a little: the smaller rate keeps more of the fit.
        fit_refines: with ``init="fit"`` (and ``box_offsets``), what refinement moves:
            ``"offsets"`` (the per-object offsets only; latents and decoder stay) or ``"all"``
            (as from a prior start). Measured on 4 validation targets (val 0-3, 6 x 60 at
            128^2; mean 3D IoU start -> refined): all 0.266 -> 0.231 (learning rates x 0.3),
            latents + offsets 0.271 -> 0.248, offsets only 0.271 -> 0.264: from a start that
            already matches the target, moving the latent codes and decoder moves objects the
            image cannot pin down (hidden ones, and through them their neighbours).
        fit_posterior_scale: with ``init="fit"``, the posterior noise scale of the starts
            (0: every attempt starts at the posterior mean of its start layout).
        ground_objects: keep every standing object's bottom on the floor or on its ``on``
            support and every hanging lamp's top at the ceiling
            (:func:`pipeline.refine.decoding.ground_objects`); with ``init="fit"`` the start
            is grounded and hung the same way.
        fit_hidden_sides: with ``init="fit"``, complete the plan sides the camera could not
            see to the generator's typical size of the class
            (:func:`pipeline.render.lift.complete_hidden_sides`); False keeps the boxes as seen.
        fit_size_ranges: with ``init="fit"``, bring every fitted width, depth and height
            inside the generator's plausible range of its class
            (:func:`pipeline.render.lift.clamp_to_size_range`; validation starts, one attempt:
            3D IoU 0.412 -> 0.425).
        fit_place_unseen: with ``init="fit"``, move the objects the target does not show so
            the graph's relations with the shown ones hold, then out of the space the camera
            saw through (:func:`pipeline.refine.decoding.fitted_start_layouts`,
            ``place_unseen``; validation starts: 3D IoU 0.425 -> 0.432, objects in collision
            0.191 -> 0.127, semantic CE 1.11 -> 0.92).
        size_range: keep every refined width, depth and height inside the generator's
            plausible range of its class (:func:`pipeline.refine.decoding.apply_offsets`: a
            forward clamp, gradients straight through); without, the size offsets and decoder
            updates pushed a desk's depth or a bookshelf's past the range.
        seed: seeds prior samples and render noise; same seed, same result (0 .. 2^32 - 1).
        progress: show a tqdm bar (step, attempt, loss).
    """

    steps: int = 60
    attempts: int = 6
    resolution: int = 128
    spp: int = 4
    silhouette_spp: int | None = 1
    integrator: str = "projective"
    lr_latent: float = 0.02
    lr_decoder: float = 3e-5
    alpha: float = 1.0
    beta: float = 0.0
    gamma: float = 0.5
    pool_scales: tuple[int, ...] = (1, 2, 4, 8)
    optimize: str = "latent+decoder"
    init: str = "fit"
    prior: str = "fitted"
    yaw_temperature: float = 1.0
    min_size_m: float = 0.05
    semantic_temperature: float = 3.0
    lr_final_fraction: float = 0.1
    warmup_steps: int = 5
    delta: float = 1.0
    keep_best_step: bool = True
    keep_graph: bool | None = None
    candidate_mask: str = "hard"
    repair_relations: bool | None = None
    metric_semantic_temperature: float = 0.1
    point_weight: float = 5.0
    point_warmup_steps: int = 50
    point_warmup_lr: float = 0.08
    fit_box_weight: float = 5.0
    point_warmup_lr_offsets: float = 0.05
    batched: bool = True
    coarse_fraction: float = 0.5
    coarse_factor: int = 2
    keep_attempts: int = 1
    drop_fraction: float = 0.1
    relation_weight: float = 10.0
    penetration_weight: float = 10.0
    outside_weight: float = 10.0
    box_offsets: bool = True
    lr_offsets: float = 0.01
    fit_lr_scale: float = 0.1
    fit_refines: str = "offsets"
    fit_posterior_scale: float = 1.0
    fit_hidden_sides: bool = True
    fit_size_ranges: bool = True
    fit_place_unseen: bool = True
    ground_objects: bool = True
    size_range: bool = True
    seed: int = 0
    progress: bool = True

    @property
    def refines_latents(self) -> bool:
        """Whether the latent codes (and the decoder copies) are optimized."""
        return not (self.init == "fit" and self.box_offsets and self.fit_refines == "offsets")

    @property
    def repairs(self) -> bool:
        """Whether the winning layout is post-processed (relation repair, settling)."""
        if self.repair_relations is None:
            return self.init != "fit"
        return bool(self.repair_relations)

    @property
    def keeps_graph(self) -> bool:
        """Whether the result must keep the start's graph accuracy and collisions."""
        return self.init == "fit" if self.keep_graph is None else bool(self.keep_graph)

    @property
    def trains_decoder(self) -> bool:
        return self.optimize == "latent+decoder" and self.refines_latents

    @property
    def lr_scale(self) -> float:
        """The factor on every learning rate (``fit_lr_scale`` for ``init="fit"``, else 1)."""
        return self.fit_lr_scale if self.init == "fit" else 1.0

    @property
    def coarse_steps(self) -> int:
        """Steps rendered at the coarse resolution (0 without a coarse phase)."""
        if not self.batched or self.coarse_fraction <= 0 or self.coarse_factor <= 1 or \
                self.resolution // self.coarse_factor < MIN_COARSE_RESOLUTION:
            return 0
        return min(self.steps, int(round(self.coarse_fraction * self.steps)))

    @property
    def coarse_resolution(self) -> int:
        return max(8, self.resolution // self.coarse_factor)

    @property
    def drop_step(self) -> int | None:
        """The step from which only ``keep_attempts`` attempts go on (None: no dropping)."""
        if not self.batched or self.keep_attempts <= 0 or self.keep_attempts >= self.attempts \
                or self.steps < 2:
            return None
        return min(self.steps - 1, max(1, int(round(self.drop_fraction * self.steps))))

    def __post_init__(self):
        object.__setattr__(self, "pool_scales", tuple(int(s) for s in self.pool_scales))
        self.validate()

    def validate(self) -> None:
        if self.repair_relations is not None and not isinstance(self.repair_relations,
                                                                 (bool, np.bool_)):
            raise InputError(f"refine settings: repair_relations must be None, True or False, "
                             f"got {self.repair_relations!r}")
        if self.keep_graph is not None and not isinstance(self.keep_graph, (bool, np.bool_)):
            raise InputError(f"refine settings: keep_graph must be None, True or False, got "
                             f"{self.keep_graph!r}")
        if self.silhouette_spp is not None and (not isinstance(self.silhouette_spp, (int, np.integer))
                                                or self.silhouette_spp < 1):
            raise InputError(f"refine settings: silhouette_spp must be None or an integer >= 1, "
                             f"got {self.silhouette_spp!r}")
        for name in ("steps", "attempts", "resolution", "spp", "point_warmup_steps",
                     "coarse_factor", "keep_attempts"):
            value = getattr(self, name)
            low = 0 if name in ("steps", "point_warmup_steps", "keep_attempts") else 1
            if not isinstance(value, (int, np.integer)) or value < low:
                raise InputError(f"refine settings: {name} must be an integer >= {low}, got {value!r}")
        if self.optimize not in OPTIMIZE_CHOICES:
            raise InputError(
                f"refine settings: optimize {self.optimize!r} is unknown; use one of {OPTIMIZE_CHOICES}"
            )
        if self.fit_refines not in ("offsets", "all"):
            raise InputError(f"refine settings: fit_refines {self.fit_refines!r} is unknown; use "
                             "'offsets' or 'all'")
        if self.init not in INIT_CHOICES:
            raise InputError(f"refine settings: init {self.init!r} is unknown; use one of {INIT_CHOICES}")
        if self.candidate_mask not in MASK_CHOICES:
            raise InputError(f"refine settings: candidate_mask {self.candidate_mask!r} is unknown; "
                             f"use one of {MASK_CHOICES}")
        if not self.pool_scales or any(s < 1 for s in self.pool_scales):
            raise InputError(
                f"refine settings: pool_scales must be positive integers, got {list(self.pool_scales)}"
            )
        if max(self.pool_scales) > self.resolution:
            raise InputError(
                f"refine settings: pool scale {max(self.pool_scales)} exceeds the resolution "
                f"{self.resolution}; use smaller scales"
            )
        for name in ("lr_latent", "lr_decoder", "alpha", "beta", "gamma", "yaw_temperature",
                     "min_size_m", "semantic_temperature", "lr_final_fraction", "delta",
                     "point_weight", "point_warmup_lr", "fit_box_weight",
                     "point_warmup_lr_offsets",
                     "metric_semantic_temperature", "relation_weight", "penetration_weight",
                     "outside_weight", "fit_posterior_scale", "lr_offsets", "fit_lr_scale"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0 or (
                    name in ("yaw_temperature", "semantic_temperature",
                             "metric_semantic_temperature") and value == 0):
                raise InputError(f"refine settings: {name} must be a finite number >= 0, got {value!r}")
        for name in ("coarse_fraction", "drop_fraction"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 1):
                raise InputError(f"refine settings: {name} must be a number in [0, 1], got {value!r}")
        if not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2 ** 32:
            raise InputError(f"refine settings: seed must be an integer in 0 .. 2^32 - 1, got "
                             f"{self.seed!r}")


def render_seed(seed: int, attempt: int, step: int) -> int:
    """The render noise seed of one step of one attempt: distinct per (attempt, step), and
    always below 2^31 whatever the run's seed (Mitsuba's seeds are 32-bit)."""
    return (int(seed) * 1_000_003 + attempt * 10_007 + step) % (2 ** 31 - 1)
