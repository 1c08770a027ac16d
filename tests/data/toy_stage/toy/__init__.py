"""``toy``: a stage that exists only in tests/test_toy_stage.py: the peak velocity of the case's
simulation, scaled by ``toy.gain``. A stage package and its entry, nothing else."""
