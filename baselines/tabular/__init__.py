"""Batched table learners on the numpy cores: one driver, SoC tabular Q on Pac-Boy, the paper's small examples."""
