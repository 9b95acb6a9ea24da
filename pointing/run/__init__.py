"""A run of the experiment: the tick-by-tick interaction loop, its run directory, checkpoints,
metrics, figures and the evaluation on fresh targets."""
