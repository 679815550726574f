"""Reproduction, calibration, figures and the ``linefollow`` command (``linefollow_experiments``)."""
