"""Flat DQN with the weights of S seeds stacked in one buffer and a hand-written forward / backward."""
