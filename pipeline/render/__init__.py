"""Stage: meshes, camera, the differentiable Mitsuba renderer, target EXRs, palette and plots."""
