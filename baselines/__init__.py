"""Policies and learners that run on the soc-envs suite.

For now: uniformly random and scripted policies (:mod:`baselines.scripted`) used by the
demo and the tests. The paper's learners (SoC tabular Q, SoC DQN, the flat baselines)
are the subject of the learners issue.
"""
