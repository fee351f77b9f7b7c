"""What every learner shares: the contract, the epoch protocol, evaluation, seeding, checkpoints, schedules, checks."""
