"""What a learned policy sees: observation features a real line-following robot can compute.

The paper's 8-bit reading alone hides the heading: ``00011000`` looks the same whether the
robot drives along the line or crosses it at 30 degrees. A real robot's microcontroller knows
more than its current reading, at no extra hardware cost, and these are the training options
(chosen in a hyper-parameter file's ``[observation]`` table, recorded in each shipped policy's
metadata JSON under ``"observation"``):

============  =======================================================================  ==========
option        what the policy gets (concatenated, in this order, as float32)           size
============  =======================================================================  ==========
``stack``     the last ``stack`` readings (8 bits each, newest first); at an           8 x stack
              episode's start the first reading repeated (a robot's ring buffer)
``previous``  the last reading that *differs* from the current one (8 bits; zeros      8
              until the reading has changed): which side the line came from
``age``       steps since the reading last changed, ``min(age, age_max) / age_max``    1
              (a timer: how long the robot has been in this band of the line)
``last_action``  the command sent last step: one-hot for the manoeuvre modes, the two  n, 2 or 1
              duties for ``pwm``, the steering for ``steer`` (the cruise command at
              the start)
``wheel_speeds``  the two wheel speeds from the encoders, divided by the cruise speed   2
``edge``      the side of the last reading that lit one outermost sensor and not the   2
              other (-1 left, +1 right, 0 none yet) and the steps since it,
              ``min(steps, age_max) / age_max``: an acute corner's outgoing line crosses
              the array's edge just before the line ends under it (the PID's branch rule)
(residual)    with ``pid_residual`` > 0: the two duties the base controller commands   2 or 5
              for the current reading (below); with the observer base also its
              estimates: line offset / sensor pitch, heading (rad), curvature x the
              array's arm (dimensionless; zeros while the line is lost)
============  =======================================================================  ==========

**A residual policy** (``pid_residual`` > 0, ``pwm`` only, ``action_repeat`` 1): the robot runs
the PID of :mod:`linefollow_agents.pid` (its gains ``pid_gains``, a :class:`PIDGains` dict;
training fills in the shipped ``pid.json``'s and records them) and the network adds a correction:
executed duties = clip(PID duties + ``pid_residual`` x action, -1, 1), the action in [-1, 1].
Residual policy learning (Silver et al. 2018, "Residual Policy Learning"): the network starts
from a controller that already follows every track, with its turning authority and lost-line
rules, and learns only what improves on it; at action 0 it is the PID exactly.
``residual_base = "observer"`` puts the observer controller of :mod:`linefollow_agents.observer`
(a Kalman estimate of the line inside the reading's band, state feedback on it; its gains
``observer_gains``, an :class:`ObserverGains` dict, the shipped ``observer.json``'s by default)
under the network instead: it is told the executed duties, so its dead-reckoning follows what
the robot really drove.

Three more options are no inputs but part of the policy, rules a line follower's firmware has
around the network (all default false): ``hold_when_lost`` makes a robot whose current reading
is 0 repeat its last command instead of the network's output, the paper's controllers' lost-line
rule (``linefollow_env.controller``); ``straight_when_lost_centred`` makes a robot whose reading
turns 0 straight after a reading centred on the bar (one run of lit sensors whose mean position
is within the middle pair) drive straight instead: the line ended under the bar's middle, a gap
or a dashed line rather than a corner, which takes the line off by a side (the rule wins over
``hold_when_lost``, which keeps a corner's turn); ``snap_at_edge`` makes a robot whose line is
seen by an outermost sensor alone turn as hard as it can toward it (the hardest level; steering
-1 or +1), as the 5-manoeuvre mode does. ``pwm`` has no straight or hardest command, so it keeps
the network's output under the last two. The network decides everywhere else, where precision
and comfort are decided. Training and evaluation apply them alike (:meth:`FeatureBuilder.executed`),
and the last command among the features is the executed one.

``ObservationConfig()`` (``stack=1`` and nothing else) is the paper's reading alone: a policy
of it is a pure function of 256 readings and :mod:`linefollow_agents.export` turns it into a
lookup table. Any other option gives the policy memory (history, timers, last command) or a
continuous input (encoder speeds), so its action is no function of the current reading and it
cannot be a 256-entry table: it needs the network (or a table over a far larger state) on the
robot.

A policy trained with ``action_repeat = k`` (DQN: a decision every k x 20 ms) sees these
features at its decision steps: the stack holds the readings of its last decisions and ``age``
counts decisions.

The same :class:`FeatureBuilder` serves training (:class:`FeatureVecEnv`, an SB3
``VecEnvWrapper``), batch evaluation (:mod:`linefollow_agents.evaluate`) and single envs
(:class:`FeatureObservation`, a Gymnasium wrapper), so what a policy saw in training is what it
sees when evaluated.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from linefollow_env.action_modes import ACTION_MODES, CONTINUOUS_WIDTHS
from linefollow_env.parameters import TIME_STEP_S, RobotParams, default_robot
from linefollow_env.sensors import pack_reading

from .observer import BatchObserverController, ObserverGains, load_observer
from .pid import BatchPIDController, PIDGains, load_pid

BITS = 8
#: The largest residual scale: a full action then moves a duty across the whole PWM range.
MAX_PID_RESIDUAL = 2.0
#: The base controllers a residual policy can correct.
RESIDUAL_BASES = ("pid", "observer")
#: The longest reading history: 2 s at the 20 ms step, far past the lateral dynamics' ~0.7 s (the
#: shipped recipes stack 4). Every robot keeps it and every replay-buffer entry holds it, so a
#: mistyped stack must fail when the file is read rather than as a TiB allocation.
MAX_STACK = round(2.0 / TIME_STEP_S)
#: The longest ``age_max`` (steps): an hour at the 20 ms step, the longest line-lost timeout and
#: time-limit margin EpisodeParams accepts; a longer timer could never reach its cap.
MAX_AGE_STEPS = round(3600.0 / TIME_STEP_S)


@dataclass(frozen=True)
class ObservationConfig:
    """Which features a policy sees (see the module docstring); the default is the reading alone."""

    stack: int = 1
    previous: bool = False
    age: bool = False
    age_max: int = 100
    last_action: bool = False
    wheel_speeds: bool = False
    edge: bool = False
    hold_when_lost: bool = False
    straight_when_lost_centred: bool = False
    snap_at_edge: bool = False
    pid_residual: float = 0.0
    pid_gains: dict[str, Any] | None = None
    residual_base: str = "pid"
    observer_gains: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        for name, high in (("stack", MAX_STACK), ("age_max", MAX_AGE_STEPS)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
                raise ValueError(f"observation.{name}={value!r} is invalid: expected an integer 1..{high}")
        for item in fields(self):
            # A TOML string or number for a switch would pass as truthy and silently turn the feature on.
            if item.type == "bool" and not isinstance(getattr(self, item.name), bool):
                raise ValueError(
                    f"observation.{item.name}={getattr(self, item.name)!r} is invalid: expected true or false"
                )
        r = self.pid_residual
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0.0 <= r <= MAX_PID_RESIDUAL:
            raise ValueError(
                f"observation.pid_residual={r!r} is invalid: expected a number in [0, {MAX_PID_RESIDUAL}] "
                "(0: no PID base controller; the duty range is [-1, 1])"
            )
        if self.pid_gains is not None:
            if not isinstance(self.pid_gains, dict):
                raise ValueError(f"observation.pid_gains={self.pid_gains!r} is invalid: expected a table of PID gains")
            PIDGains.from_dict(self.pid_gains)  # names a bad gain
        if self.residual_base not in RESIDUAL_BASES:
            raise ValueError(
                f"observation.residual_base={self.residual_base!r} is invalid: expected one of {list(RESIDUAL_BASES)}"
            )
        if self.residual_base == "observer" and self.pid_gains is not None:
            raise ValueError(
                "observation.pid_gains is the PID base's: with residual_base='observer' give the lost-line PID "
                "as observation.observer_gains.pid"
            )
        if self.observer_gains is not None:
            if self.residual_base != "observer":
                raise ValueError(
                    f"observation.observer_gains needs residual_base='observer', got {self.residual_base!r}"
                )
            if not isinstance(self.observer_gains, dict):
                raise ValueError(
                    f"observation.observer_gains={self.observer_gains!r} is invalid: expected a table of observer gains"
                )
            ObserverGains.from_dict(self.observer_gains)  # names a bad gain

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> ObservationConfig:
        if data is not None and not isinstance(data, dict):
            raise ValueError(f"observation={data!r} is invalid: expected an [observation] table")
        data = dict(data or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown observation option(s) {unknown}: expected any of {sorted(names)}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def reading_only(self) -> bool:
        """True when the policy sees nothing but the current reading (exportable as a table)."""
        rules = {"hold_when_lost": self.hold_when_lost, "snap_at_edge": self.snap_at_edge}
        return self == ObservationConfig(age_max=self.age_max, **rules)

    @property
    def env_observation_mode(self) -> str:
        """The env's ``observation_mode`` the features are computed from."""
        return "reading+speeds" if self.wheel_speeds else "reading"

    def size(self, action_mode: str) -> int:
        n = BITS * self.stack + BITS * self.previous + int(self.age)
        if self.last_action:
            n += action_width(action_mode)
        residual = (5 if self.residual_base == "observer" else 2) if self.pid_residual > 0 else 0
        return n + 2 * self.wheel_speeds + 2 * self.edge + residual

    def resolved(self) -> ObservationConfig:
        """This config with the base controller's gains written in (the shipped ``pid.json``'s or
        ``observer.json``'s when a residual policy names none; the observer's lost-line PID too),
        so a policy's metadata pins what it was trained over."""
        if self.pid_residual <= 0:
            return self
        if self.residual_base == "observer":
            gains = load_observer() if self.observer_gains is None else ObserverGains.from_dict(self.observer_gains)
            return replace(self, observer_gains=gains.resolved().to_dict())
        if self.pid_gains is None:
            return replace(self, pid_gains=load_pid().to_dict())
        return self

    def describe(self, action_mode: str) -> str:
        """One line saying what the policy sees (for the metadata JSON and the docs)."""
        parts = [
            f"the last {self.stack} IR readings (8 bits each, newest first)"
            if self.stack > 1
            else "the current IR reading (8 bits)"
        ]
        if self.previous:
            parts.append("the last different reading (8 bits)")
        if self.age:
            parts.append(f"steps since the reading changed (min(age, {self.age_max}) / {self.age_max})")
        if self.last_action:
            kind = "one-hot" if ACTION_MODES[action_mode] else "two duties" if action_mode == "pwm" else "steering"
            parts.append(f"the last command ({kind})")
        if self.wheel_speeds:
            parts.append("both wheel encoder speeds / cruise speed")
        if self.edge:
            parts.append(
                f"the side of the last outermost-sensor sighting and min(steps since, {self.age_max}) / {self.age_max}"
            )
        if self.pid_residual > 0 and self.residual_base == "observer":
            parts.append("the observer base controller's two duties and its estimates (offset, heading, curvature)")
        elif self.pid_residual > 0:
            parts.append("the PID base controller's two duties")
        rules = "; reading 0: the last command is repeated" if self.hold_when_lost else ""
        rules += "; reading 0 after a centred reading: straight" if self.straight_when_lost_centred else ""
        rules += "; line at an outermost sensor alone: the hardest turn toward it" if self.snap_at_edge else ""
        if self.pid_residual > 0:
            base = "observer" if self.residual_base == "observer" else "PID"
            rules += f"; duties: the {base}'s + {self.pid_residual:g} x the action (a residual policy)"
        return "; ".join(parts) + f": {self.size(action_mode)} floats" + rules


#: ``straight_when_lost_centred``: a centred reading's mean lit position lies within this many
#: sensor pitches of the bar's centre (the middle pair of an even bar, the middle sensor and half
#: of each neighbour's pitch of an odd one).
CENTRED_HALF_WIDTH_SENSORS = 0.5


def centred_readings(bits: np.ndarray) -> np.ndarray:
    """Which readings (rows of bits, sensor 0 leftmost) are one run of lit sensors centred on the
    bar: its mean position within :data:`CENTRED_HALF_WIDTH_SENSORS` of the centre (on 8 sensors:
    the middle pair lit, either of them alone, or a wider run around them, as a perpendicular line
    gives)."""
    lit = np.asarray(bits) > 0.5
    count = lit.sum(axis=1)
    index = np.arange(lit.shape[1])
    first = np.where(lit, index, lit.shape[1]).min(axis=1)
    last = np.where(lit, index, -1).max(axis=1)
    mean = (lit * index).sum(axis=1) / np.maximum(count, 1)
    off_centre = np.abs(mean - (lit.shape[1] - 1) / 2)
    return (count > 0) & (last - first + 1 == count) & (off_centre <= CENTRED_HALF_WIDTH_SENSORS)


def action_width(action_mode: str) -> int:
    """Floats the last command takes among the features: a one-hot index, two duties, or a steering value."""
    levels = ACTION_MODES[action_mode]
    return 2 * levels + 1 if levels else CONTINUOUS_WIDTHS[action_mode]


class FeatureBuilder:
    """Batched, stateful computation of the features of :class:`ObservationConfig` for N robots.

    Call :meth:`reset` with the env's observations of the robots that (re)start and
    :meth:`step` with the actions just sent and the observations that followed; both return
    the features of all robots, shape ``(N, size)``, float32.
    """

    def __init__(
        self, config: ObservationConfig, action_mode: str, num_envs: int, robot: RobotParams | None = None
    ) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r} is invalid: expected one of {list(ACTION_MODES)}")
        self.config = config
        self.action_mode = action_mode
        self.levels = ACTION_MODES[action_mode]
        self.num_envs = int(num_envs)
        robot = robot or default_robot()
        self.cruise_speed = robot.cruise_speed_m_s
        self.cruise_duty = robot.manoeuvres.cruise_duty
        self.size = config.size(action_mode)
        n = self.num_envs
        self.history = np.zeros((n, config.stack, BITS), dtype=np.float32)
        self.previous = np.zeros((n, BITS), dtype=np.float32)
        self.age = np.zeros(n, dtype=np.int64)
        self.action = np.zeros((n, action_width(action_mode)), dtype=np.float32)
        self.speeds = np.zeros((n, 2), dtype=np.float32)
        self.edge_side = np.zeros(n, dtype=np.float32)
        self.edge_age = np.full(n, config.age_max, dtype=np.int64)
        #: The base controller of a residual policy (the PID or the observer) and its duties for
        #: the current readings.
        self.pid: BatchPIDController | BatchObserverController | None = None
        self.pid_duties = np.zeros((n, 2))  # float64: at action 0 the duties are the base's to the bit
        #: The observer's estimates as features: offset in sensor pitches, heading (rad), curvature x the array's arm.
        self.estimate_scale = np.array([1.0 / robot.sensors.pitch_m, 1.0, robot.sensors.offset_m])
        if config.pid_residual > 0:
            if action_mode != "pwm":
                raise ValueError(
                    f"observation.pid_residual={config.pid_residual} needs action_mode='pwm' "
                    f"(the base controller commands two duties), got {action_mode!r}"
                )
            resolved = config.resolved()
            if config.residual_base == "observer":
                self.pid = BatchObserverController(n, ObserverGains.from_dict(resolved.observer_gains), robot)
            else:
                self.pid = BatchPIDController(n, PIDGains.from_dict(resolved.pid_gains), robot)

    @property
    def space(self) -> spaces.Box:
        # Duties lie in [-1, 1], speeds / cruise within about +-1.7 (duty 1 over cruise duty 0.6).
        return spaces.Box(-np.inf, np.inf, shape=(self.size,), dtype=np.float32)

    @staticmethod
    def split(observation: Any) -> tuple[np.ndarray, np.ndarray | None]:
        """(bits (N, 8), wheel speeds (N, 2) or None) of a batch of env observations."""
        if isinstance(observation, dict):
            return np.asarray(observation["reading"]), np.asarray(observation["wheel_speeds"])
        return np.asarray(observation), None

    def _start_action(self) -> np.ndarray:
        row = np.zeros(self.action.shape[1], dtype=np.float32)
        if self.levels:
            row[self.levels] = 1.0  # the robot starts driving straight at cruise
        elif self.action_mode == "pwm":
            row[:] = self.cruise_duty  # ("steer": 0, straight)
        return row

    def reset(self, observation: Any, indices: np.ndarray | None = None) -> np.ndarray:
        """Start robots ``indices`` (default all) afresh from ``observation`` (a batch of all N)."""
        idx = np.arange(self.num_envs) if indices is None else np.asarray(indices, dtype=np.int64)
        bits, speeds = self.split(observation)
        self.history[idx] = bits[idx, None, :].astype(np.float32)
        self.previous[idx] = 0.0
        self.age[idx] = 0
        self.action[idx] = self._start_action()
        if speeds is not None:
            self.speeds[idx] = speeds[idx]
        if self.config.edge:
            self.edge_side[idx] = 0.0
            self.edge_age[idx] = self.config.age_max
            self._see_edges(bits.astype(np.float32), idx)
        if self.pid is not None:
            self.pid.reset(np.isin(np.arange(self.num_envs), idx))
            self.pid_duties[idx] = self.pid.step_rows(pack_reading(bits[idx]), idx)
        return self.features()

    @property
    def observer(self) -> bool:
        return isinstance(self.pid, BatchObserverController)

    def _see_edges(self, bits: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Record the robots (of ``rows``, default all) whose reading lights one outermost sensor alone."""
        rows = np.arange(self.num_envs) if rows is None else rows
        side = bits[rows, -1] - bits[rows, 0]  # sensor 0 is the leftmost
        seen = rows[side != 0]
        self.edge_side[seen] = side[side != 0]
        self.edge_age[seen] = 0

    def executed(self, actions: Any) -> Any:
        """The actions the robots execute: ``actions``, except where a rule of the config applies
        (``hold_when_lost``, ``straight_when_lost_centred``, ``snap_at_edge``; a copy is changed,
        never ``actions``)."""
        c = self.config
        if self.pid is not None:
            actions = self.pid_duties + c.pid_residual * np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
            actions = np.clip(actions, -1.0, 1.0)
        if not (c.hold_when_lost or c.straight_when_lost_centred or c.snap_at_edge):
            return actions
        reading = self.history[:, 0]
        none = np.zeros(self.num_envs, dtype=bool)
        no_line = ~reading.any(axis=1)
        lost = no_line if c.hold_when_lost else none
        # At reading 0 the last different reading is the one the line was lost from.
        straight = c.straight_when_lost_centred and self.action_mode != "pwm"
        gap = no_line & centred_readings(self.previous) if straight else none
        # Sensor 0 is the leftmost: the line there alone means turn left (negative), the last one right.
        snap = c.snap_at_edge and self.action_mode != "pwm"
        alone = (reading.sum(axis=1) == 1) & snap
        edge_left = alone & (reading[:, 0] == 1)
        edge_right = alone & (reading[:, -1] == 1)
        if not (lost.any() or gap.any() or edge_left.any() or edge_right.any()):
            return actions
        out = np.array(actions, copy=True)
        last = self.action.argmax(axis=1) if self.levels else self.action
        out[lost] = last[lost].reshape(out[lost].shape)
        out[gap] = self.levels if self.levels else 0.0  # the straight command (steering 0)
        hardest = (0, 2 * self.levels) if self.levels else (-1.0, 1.0)
        out[edge_left] = hardest[0]
        out[edge_right] = hardest[1]
        return out

    def step(self, actions: Any, observation: Any) -> np.ndarray:
        """Advance every robot by one step: ``actions`` sent, then ``observation`` seen."""
        bits, speeds = self.split(observation)
        bits = bits.astype(np.float32)
        changed = np.any(bits != self.history[:, 0], axis=1)
        self.previous[changed] = self.history[changed, 0]
        self.age[changed] = 0
        self.age[~changed] += 1
        self.history[:, 1:] = self.history[:, :-1]
        self.history[:, 0] = bits
        if self.config.edge:
            self.edge_age += 1
            self._see_edges(bits)
        actions = np.asarray(actions)
        if self.observer:
            # The observer dead-reckons from the duties the robots drove (the residual's included).
            self.pid_duties[:] = self.pid(pack_reading(bits), executed=actions.reshape(self.num_envs, 2))
        elif self.pid is not None:
            self.pid_duties[:] = self.pid(pack_reading(bits))
        if self.levels:
            self.action[:] = 0.0
            self.action[np.arange(self.num_envs), actions.reshape(-1).astype(np.int64)] = 1.0
        else:
            self.action[:] = np.clip(actions.reshape(self.num_envs, self.action.shape[1]), -1.0, 1.0)
        if speeds is not None:
            self.speeds[:] = speeds
        return self.features()

    def features(self) -> np.ndarray:
        c = self.config
        parts = [self.history.reshape(self.num_envs, -1)]
        if c.previous:
            parts.append(self.previous)
        if c.age:
            parts.append((np.minimum(self.age, c.age_max) / c.age_max).astype(np.float32)[:, None])
        if c.last_action:
            parts.append(self.action)
        if c.wheel_speeds:
            parts.append(self.speeds / self.cruise_speed)
        if c.edge:
            age = (np.minimum(self.edge_age, c.age_max) / c.age_max).astype(np.float32)
            parts.append(np.stack([self.edge_side, age], axis=1))
        if self.pid is not None:
            parts.append(self.pid_duties)
        if self.observer:
            parts.append(self.pid.estimates() * self.estimate_scale)
        return np.concatenate(parts, axis=1).astype(np.float32)


class FeatureVecEnv(VecEnvWrapper):
    """An SB3 ``VecEnvWrapper`` giving a vector env's policy the features of ``config``.

    ``venv``'s observations must be its ``config.env_observation_mode``. Terminal observations
    (``infos[i]["terminal_observation"]``, used by SB3 to bootstrap time-outs) are turned into
    features from the history before the reset, so they are exactly what the policy would have
    seen had the episode gone on.
    """

    def __init__(
        self, venv: Any, config: ObservationConfig, action_mode: str, robot: RobotParams | None = None
    ) -> None:
        self.builder = FeatureBuilder(config, action_mode, venv.num_envs, robot)
        super().__init__(venv, observation_space=self.builder.space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        return self.builder.reset(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self.builder.executed(np.asarray(actions))
        self.venv.step_async(self._actions)

    def step_wait(self) -> Any:
        observations, rewards, dones, infos = self.venv.step_wait()
        b = self.builder
        done = np.flatnonzero(dones)
        if done.size:
            # Terminal features: step the builder on the terminal observations, keep those rows.
            terminal = _replace_rows(observations, done, [infos[i]["terminal_observation"] for i in done])
            final = b.step(self._actions, terminal)
            for i in done:
                infos[i]["terminal_observation"] = final[i]
            features = b.reset(observations, done)
        else:
            features = b.step(self._actions, observations)
        return features, rewards, dones, infos


def _replace_rows(observations: Any, rows: np.ndarray, values: list[Any]) -> Any:
    """A copy of a batch of observations with ``rows`` replaced by ``values`` (arrays or dicts)."""
    if isinstance(observations, dict):
        out = {key: np.array(value, copy=True) for key, value in observations.items()}
        for row, value in zip(rows, values, strict=True):
            for key in out:
                out[key][row] = value[key]
        return out
    out = np.array(observations, copy=True)
    for row, value in zip(rows, values, strict=True):
        out[row] = value
    return out


class FeatureObservation(gym.ObservationWrapper):
    """The features of ``config`` on a single :class:`~linefollow_env.env.LineFollowEnv`.

    Build the env with ``observation_mode=config.env_observation_mode``. For users who step one
    robot (a real robot's loop looks like this one); evaluation uses the batched builder.
    """

    def __init__(self, env: gym.Env, config: ObservationConfig) -> None:
        super().__init__(env)
        base = env.unwrapped
        self.builder = FeatureBuilder(config, base.action_mode, 1, base.robot)
        self.observation_space = self.builder.space

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        return self.builder.reset(_batch_of_one(observation))[0], info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        action = self.builder.executed(np.asarray(action)[None])[0]
        observation, reward, terminated, truncated, info = self.env.step(action)
        features = self.builder.step(np.asarray(action)[None], _batch_of_one(observation))[0]
        return features, reward, terminated, truncated, info

    def observation(self, observation: Any) -> Any:  # pragma: no cover - reset/step do the work
        return observation


def _batch_of_one(observation: Any) -> Any:
    if isinstance(observation, dict):
        return {key: np.asarray(value)[None] for key, value in observation.items()}
    return np.asarray(observation)[None]


__all__ = ["FeatureBuilder", "FeatureObservation", "FeatureVecEnv", "ObservationConfig"]
