"""Stage: layout refinement by differentiable rendering (paper section 3.2), with the reference
implementation's weak spots (numbered 6-9 below) fixed.

Pipeline of one refinement attempt::

    z (O, 64) --decoder--> boxes_norm (O, 6), angle_logits (O, 24)
      --decoded_params--> LayoutParams (centres, sizes in metres, circular soft yaw)
      --LayoutRenderer--> RenderedViews (depth (H, W), soft semantics (C, H, W))
      --refinement_loss vs the target--> scalar --backward--> Adam step on z (+ decoder copy)

Choices, and how they read the paper:

* **Start**: z comes from the *prior* given only the scene graph (``init="prior"``), never from
  the target's own layout (weak spot 6). The paper's protocol, z from the encoder's posterior of
  the ground-truth layout, is available as ``init="posterior"`` for side-by-side benchmarks only.
* **Optimizer**: one Adam per attempt, kept across its steps (momentum survives; weak spot 7).
  It updates the latent codes and, with ``optimize="latent+decoder"``, a per-attempt deep copy of
  the decoder weights; the loaded model is never modified.
* **Class-conditioned depth** (paper eq. for ``D_c``): for class c with per-pixel weight
  ``w_c``, ``D_c = w_c * D + (1 - w_c) * m_c`` with ``m_c = sum(w_c D) / (sum(w_c) + eps)``, the
  mean depth of class c. With one-hot weights this is exactly the paper's definition (keep D
  where S == c, fill the rest with the class mean). The target's weights are the one-hot of its
  labels. The candidate's are, by default (``candidate_mask="hard"``), the one-hot of its *own*
  labels: the paper's definition on both images, so the loss is 0 at the true layout, and the
  gradient reaches the layout through the depth (silhouettes included) while the semantic term
  moves the label regions. The soft semantics as weights (``"soft"``, differentiable masks) or
  a straight-through mix are options; both did worse (see ``RefineSettings.candidate_mask``).
  The sum runs over the classes present in the *target* image (room shell,
  label 0, included): a class the target does not show has no defined target map; the semantic
  term is what penalizes showing it. The candidate's class means are shrunk towards the
  target's by one pseudo-pixel, so a class the candidate hides has the target's mean (no cliff
  in the loss; measured: without it a hidden lamp made the loss jump from 0.5 to 8.7).
* **Depth L2** per class is the mean over pixels of the squared difference, summed over classes.
* **Semantic CE**: ``-sum_c p_target,c log p_cand,c`` per pixel, averaged; candidate
  probabilities are mixed with ``eps/C`` (label smoothing) so a class the renderer gives exactly
  zero costs a finite ``-log(eps/C)``.
* **Multi-scale average pooling** (weak spot 9): ``avg_pool2d`` with kernel = stride = s for every
  s in ``pool_scales``, applied to both candidate and target class-conditioned depth maps and
  semantic probability maps; each term is averaged over the scales. s = 1 is the full image.
* **Size L1**: mean over objects and axes of ``|s_t - s_0|`` (metres) against the sizes the
  attempt started from.
* **Rotation**: circular soft-argmax (weak spot 8): ``yaw = atan2(sum_k p_k sin(theta_k),
  sum_k p_k cos(theta_k))`` with ``theta_k = k * 15 deg``; bins 23 and 0 are neighbours.
* **Gradients**: one render per backward (measured: several renders with changed scene
  parameters in one autograd graph give wrong gradients).
* **Attempts**: ``attempts`` independent starts (different prior samples, or boxes fitted to the
  target: ``init="fit"``), in lock step by default (:mod:`pipeline.refine.batched`: one
  vectorized decode of the per-attempt decoder copies, one loss, one Adam step; one shared
  Mitsuba scene, :mod:`pipeline.render.attempts`), with a coarse first half and early
  dropping of the losing attempts. Each attempt's result is its lowest-loss full-resolution
  iterate (``keep_best_step``; the start and the final layout included), and the live attempt
  with the lowest such loss wins. Learning rates decay (cosine) to ``lr_final_fraction``.
* **Physical and graph terms** (:mod:`pipeline.refine.physics`): hinges on the graph's
  relations, on interpenetration of pairs the graph does not stack, and on leaving the room.
"""
