"""Registry entry points (``linefollow_env.envs.linefollow``), so ``gym.pprint_registry()``
lists our ids under their own heading."""
