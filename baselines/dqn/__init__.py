"""Our DQN: agent and replay, the paper's networks, the SoC and flat Catch learners, the paper's hyper-parameters."""
