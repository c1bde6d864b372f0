"""Stage: the 3D-SLN network, its checkpoints and priors, training, sampling and the baselines."""
