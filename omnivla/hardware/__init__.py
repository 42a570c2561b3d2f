"""From hardware to a dataset and from a checkpoint to an arm: sensor streams aligned to the control tick,
lerobot robots and teleoperators (the real SO-101, or the MuJoCo benchmark behind the same interface), the
record command and the deploy command."""
