"""The SB3 baselines: DQN-clipped and DQN-scaled (Pop-Art), the paper's networks as features extractors."""
