"""The games, batched and pure numpy: every array has a leading batch axis B (B = 1 is one env).

Nothing here imports gymnasium, pettingzoo or torch. Randomness comes only from the
``np.random.Generator`` objects passed in (:class:`soc_envs.core.rng.BatchUniforms`).
"""
