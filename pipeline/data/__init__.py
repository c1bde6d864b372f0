"""Stage: layouts, geometric relations between boxes, the procedural rooms and the data sets."""
