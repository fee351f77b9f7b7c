"""Linear Q-learning baselines: Pac-Boy (17,252 binary features) and Catch (the SoC agents' observations)."""
