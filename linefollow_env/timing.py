"""Sensor and actuator latency and the sensor's sampling period (:class:`~linefollow_env.parameters.TimingParams`).

A real robot does not sense and act at the instant of its control step: the reading is sampled
at the array's own period and reaches the controller some steps later, and a command reaches
the motors some steps after it was given. :class:`DelayLine` models both around the
simulator's step, per robot, with ring buffers:

* **actuator**: the duties commanded at step t are stored and the ones of step t - k are
  applied (the start duty before that), so the physics (numpy path or numba kernel alike) is
  stepped with the delayed duties;
* **sensor**: after the step, the true reading is sampled if a sampling instant fell in the
  step (else the last sample is held), stored, and the sample of k steps ago is what the robot
  reads (``sim.reading`` / ``sim.bits``, hence the observations, the infos and the hand-coded
  controllers). The episode's rules and metrics (line lost, errors) use the true reading.

The simulator builds one only when a robot's timing is not the default, so the default robot
steps exactly as without this module.
"""

from __future__ import annotations

import numpy as np

from .parameters import TimingParams

#: Slack on the sampling instants' comparison (s): the step times are sums of dt.
SAMPLING_SLACK_S = 1e-9


class DelayLine:
    """Per-robot latencies and sampling of ``n`` robots with ``count`` sensors each, at control step ``dt_s``."""

    def __init__(self, n: int, count: int, dt_s: float, timing: TimingParams) -> None:
        self.dt_s = float(dt_s)
        self.sensor_latency = np.full(n, timing.sensor_latency_steps, dtype=np.int64)
        self.actuator_latency = np.full(n, timing.actuator_latency_steps, dtype=np.int64)
        self.sensor_period_s = np.full(n, self._period(timing.sensor_period_s))
        self.tick = np.zeros(n, dtype=np.int64)
        self.count = count
        self._allocate()

    def _period(self, period_s: float | None) -> float:
        period = self.dt_s if period_s is None else float(period_s)
        if period < self.dt_s - SAMPLING_SLACK_S:
            raise ValueError(
                f"sensor_period_s={period_s!r} is invalid: expected at least the control step "
                f"{self.dt_s} s (the array is read once per step at most)"
            )
        return period

    def _allocate(self) -> None:
        n = len(self.tick)
        self.readings = np.zeros((n, int(self.sensor_latency.max()) + 1), dtype=np.int64)
        self.bits = np.zeros((n, self.readings.shape[1], self.count), dtype=bool)
        self.duties = np.zeros((n, int(self.actuator_latency.max()) + 1, 2))
        self.sample_reading = np.zeros(n, dtype=np.int64)
        self.sample_bits = np.zeros((n, self.count), dtype=bool)

    def set_robot(self, index: int, timing: TimingParams) -> None:
        """Robot ``index``'s timing (domain randomisation): set it just before that robot's :meth:`reset`."""
        self.sensor_period_s[index] = self._period(timing.sensor_period_s)
        self.sensor_latency[index] = timing.sensor_latency_steps
        self.actuator_latency[index] = timing.actuator_latency_steps
        if timing.sensor_latency_steps >= self.readings.shape[1]:
            size = timing.sensor_latency_steps + 1
            self.readings, self.bits = _grow(self.readings, self.tick, size), _grow(self.bits, self.tick, size)
        if timing.actuator_latency_steps >= self.duties.shape[1]:
            self.duties = _grow(self.duties, self.tick, timing.actuator_latency_steps + 1)

    def reset(self, indices: np.ndarray, reading: np.ndarray, bits: np.ndarray, duty: np.ndarray) -> None:
        """Robots ``indices`` start: the sensors have read ``reading`` and the motors held ``duty`` for ever."""
        self.tick[indices] = 0
        self.sample_reading[indices] = reading
        self.sample_bits[indices] = bits
        self.readings[indices] = np.asarray(reading)[:, None]
        self.bits[indices] = np.asarray(bits)[:, None, :]
        self.duties[indices] = np.asarray(duty)[:, None, :]

    def actuate(self, commanded: np.ndarray) -> np.ndarray:
        """The duties ``(N, 2)`` that reach the motors this step, given this step's commands."""
        rows = np.arange(len(self.tick))
        size = self.duties.shape[1]
        self.duties[rows, self.tick % size] = commanded
        return self.duties[rows, (self.tick - self.actuator_latency) % size].copy()

    def sense(self, reading: np.ndarray, bits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """After a step with true ``reading``/``bits``: the reading and bits the robots get."""
        self.tick += 1
        rows = np.arange(len(self.tick))
        # A sampling instant j * period in (t - 1, t] steps: sample now.
        now = self.tick * self.dt_s
        due = np.floor((now + SAMPLING_SLACK_S) / self.sensor_period_s) > np.floor(
            (now - self.dt_s + SAMPLING_SLACK_S) / self.sensor_period_s
        )
        self.sample_reading[due] = reading[due]
        self.sample_bits[due] = bits[due]
        size = self.readings.shape[1]
        self.readings[rows, self.tick % size] = self.sample_reading
        self.bits[rows, self.tick % size] = self.sample_bits
        past = (self.tick - self.sensor_latency) % size
        return self.readings[rows, past].copy(), self.bits[rows, past].copy()


def _grow(ring: np.ndarray, tick: np.ndarray, size: int) -> np.ndarray:
    """``ring`` (N, S, ...) indexed by ``tick % S`` re-laid out for ``tick % size``, keeping the last S entries.

    Robots in mid-episode read at most S - 1 steps back, all kept: their delays are unchanged.
    """
    old_size = ring.shape[1]
    grown = np.zeros((ring.shape[0], size, *ring.shape[2:]), dtype=ring.dtype)
    rows = np.arange(ring.shape[0])[:, None]
    back = tick[:, None] - np.arange(old_size)[None, :]
    grown[rows, back % size] = ring[rows, back % old_size]
    return grown
