"""Stage: layout metrics (scene-graph accuracy, 3D IoU, L1, diversity, collisions)."""
