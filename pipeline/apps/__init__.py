"""Stage: applications on top of the stages (generation folders, evaluation tables, exemplars,
pictures, export)."""
