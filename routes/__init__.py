"""The paper's four routes as scenario files (installed as ``linefollow_env.routes``)."""
