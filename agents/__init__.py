"""Controllers and evaluation for linefollow-env (installed as ``linefollow_agents``)."""
