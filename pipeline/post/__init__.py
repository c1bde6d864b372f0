"""Stage: post-processing of generated layouts (relation repair, settling onto supports)."""
