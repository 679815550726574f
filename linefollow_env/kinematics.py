"""The paper's discrete differential-drive kinematics, eq. (7), over a batch of robots.

Pose is the axle midpoint ``(x, y)`` in metres and the heading ``theta`` in radians,
counter-clockwise from +x. Each step integrates with the heading at the step's midpoint::

    x += dt v cos(theta + dt omega / 2),  y += dt v sin(theta + dt omega / 2),  theta += dt omega

with ``v = (v_l + v_r) / 2`` and ``omega = (v_r - v_l) / d``.
"""

from __future__ import annotations

import numpy as np


def body_rates(v_left_m_s: np.ndarray, v_right_m_s: np.ndarray, track_width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed (m/s) and yaw rate (rad/s, counter-clockwise positive)."""
    return 0.5 * (v_left_m_s + v_right_m_s), (v_right_m_s - v_left_m_s) / track_width_m


def integrate_pose(pose: np.ndarray, v_m_s: np.ndarray, omega_rad_s: np.ndarray, dt_s: float) -> None:
    """Advance poses ``(N, 3)`` = (x, y, theta) in place by one step of eq. (7).

    theta is left unwrapped (continuous), so heading histories need no unwrapping.
    """
    mid_heading = pose[:, 2] + 0.5 * dt_s * omega_rad_s
    pose[:, 0] += dt_s * v_m_s * np.cos(mid_heading)
    pose[:, 1] += dt_s * v_m_s * np.sin(mid_heading)
    pose[:, 2] += dt_s * omega_rad_s
