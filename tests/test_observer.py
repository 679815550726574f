"""The observer baseline: its bands against the sensor model, its estimate against the simulator's
truth, the lost line, batching, tuning, the shipped file."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from linefollow_agents.observer import (
    GRID,
    OBSERVER_FILE,
    BatchObserverController,
    ObserverGains,
    ObserverPolicy,
    band_table,
    load_observer,
    tune_observer,
    worst_ratio,
)
from linefollow_agents.pid import BatchPIDController, centroid_table, load_pid
from linefollow_env import BatchSimulator
from linefollow_env.floor import floor_brightness
from linefollow_env.motor import wheel_speeds_rad_s
from linefollow_env.parameters import RobotParams, default_robot
from linefollow_env.scenario import resolve_scenario
from linefollow_env.sensors import detect_line, pack_reading

#: The reference robot: pitch 0.1 m, 8 sensors; the paper's 0.15 m line.
ROBOT = RobotParams()
GAINS = ObserverGains(offset_gain_rad_s_per_m=6.0, heading_gain_per_s=6.0, pid=load_pid())


def test_bands_of_hand_chosen_readings():
    """Sensors at +-0.05, +-0.15 .. m, a 0.15 m line: both centre sensors lit while |e| < 0.025; the
    right one alone for 0.025 < e < 0.075 (the left dark beyond 0.025, the next one lit from 0.075)."""
    low, high = band_table(ROBOT, 0.15)
    expected = {
        "00011000": (-0.025, 0.025),
        "00001000": (0.025, 0.075),
        "00001100": (0.075, 0.125),
        "00010000": (-0.075, -0.025),
        "00000001": (0.325, 0.425),  # the outermost: its neighbour dark from 0.325, itself lit to 0.425
    }
    for bits, (lo, hi) in expected.items():
        assert (low[int(bits, 2)], high[int(bits, 2)]) == pytest.approx((lo, hi), abs=1e-12), bits
    for bits in ("00000000", "11111111", "10000001", "00101000"):  # no single square-on line gives these
        assert math.isnan(low[int(bits, 2)]) and math.isnan(high[int(bits, 2)]), bits


@pytest.mark.parametrize("width_m", [0.15, 0.12, 0.2])
def test_bands_hold_every_position_the_sensor_model_reads(width_m):
    """The floor and sensor model of the simulator, a straight line square under the array at 20,001
    offsets: each offset lies inside its reading's band, and the bands tile the array's span."""
    robot = default_robot()
    low, high = band_table(robot, width_m)
    sensors = robot.sensors
    centres = (np.arange(sensors.count) - (sensors.count - 1) / 2.0) * sensors.pitch_m
    e = np.linspace(-0.4, 0.4, 20_001)
    distance = np.abs(e[:, None] - centres[None, :])
    bits = detect_line(floor_brightness(distance, width_m, 0.85, 0.15), sensors)
    readings = pack_reading(bits)
    seen = readings > 0
    assert seen.mean() > 0.9
    inside = (e >= low[readings] - 1e-9) & (e <= high[readings] + 1e-9)
    assert inside[seen].all()


def test_the_estimate_knows_more_than_the_reading():
    """Route-2 with the observer driving: its estimate of the line's offset under the array against
    the simulator's (axle offset + array arm x sin heading error) is closer than the reading's
    centroid and than the centred band's own spread (0.052 m / sqrt 12 = 0.015 m): measured 0.010 m
    against the centroid's 0.013 m (the gains of this file)."""
    robot = default_robot()
    scenario = resolve_scenario("route2")
    sim = BatchSimulator(scenario.route, robot, 1, scenario.floor)
    sim.reset(np.arange(1), scenario.start)
    controller = BatchObserverController(1, GAINS, robot)
    arm = robot.sensors.offset_m
    estimate, truth, centroid = [], [], []
    table = centroid_table(robot)
    for _ in range(2500):
        duties = controller(sim.reading.copy())
        truth.append(sim.lateral_error_m[0] + arm * math.sin(sim.heading_error_rad[0]))
        estimate.append(controller.estimates()[0, 0])
        centroid.append(table[sim.reading[0]])
        sim.step(duties)
    estimate, truth, centroid = map(np.array, (estimate, truth, centroid))
    band_spread = 2 * 0.026 / math.sqrt(12)
    observer_rms = float(np.sqrt(np.mean((estimate - truth) ** 2)))
    assert observer_rms < 0.75 * band_spread
    assert observer_rms < 0.85 * float(np.sqrt(np.nanmean((centroid - truth) ** 2)))


def test_lost_line_duties_are_the_pids():
    """While the reading is 00000000 the observer drives the PID's lost-line rule, fed the same
    readings as a PID alone; on the line it does not (its own feedback)."""
    readings = [0b00011000, 0b00001000, 0b00000100, 0b00000001, 0, 0, 0, 0b00000011]
    observer = BatchObserverController(1, GAINS, ROBOT)
    pid = BatchPIDController(1, GAINS.pid, ROBOT)
    for k, r in enumerate(readings):
        got, alone = observer(np.array([r])), pid(np.array([r]))
        if r == 0:
            np.testing.assert_array_equal(got, alone)
        elif k > 0:
            assert not np.array_equal(got, alone)


def test_centred_and_aligned_it_drives_straight_at_cruise():
    controller = BatchObserverController(1, GAINS, ROBOT)
    for _ in range(50):
        out = controller(np.array([0b00011000]))
    np.testing.assert_allclose(out, [[ROBOT.manoeuvres.cruise_duty] * 2], rtol=0, atol=1e-12)
    # the line seen right of centre: it turns right (the left wheel faster), as the PID
    out = controller(np.array([0b00001000]))
    assert out[0, 0] > out[0, 1]


def test_batches_do_not_change_a_robot():
    """Mixed gains and readings: each robot's duties in a batch of four equal its own batch of one's, bit for bit."""
    rng = np.random.default_rng(3)
    gains = [GAINS, ObserverGains(offset_gain_rad_s_per_m=3.0, heading_gain_per_s=12.0, line_width_m=0.12)] * 2
    sequence = rng.choice([0, 0b00011000, 0b00001000, 0b00010000, 0b00001100, 0b11111111], size=(60, 4))
    together = BatchObserverController(4, gains, ROBOT)
    alone = [BatchObserverController(1, g, ROBOT) for g in gains]
    for step in sequence:
        both = together(step)
        for i, controller in enumerate(alone):
            np.testing.assert_array_equal(both[i], controller(step[i : i + 1])[0])
    together.reset(np.array([True, False, False, False]))
    alone[0].reset()
    np.testing.assert_array_equal(together(sequence[0])[0], alone[0](sequence[0][:1])[0])


def test_gains_without_a_pid_read_the_shipped_one_once(monkeypatch):
    """Gains that name no lost-line PID get the shipped pid.json's, read once per distinct gain set,
    not once a robot (4096 robots had read it 4096 times: 11.6 s to build the controller)."""
    import linefollow_agents.observer as observer

    reads = []

    def counting_load_pid() -> object:
        reads.append(1)
        return load_pid()

    monkeypatch.setattr(observer, "load_pid", counting_load_pid)
    plain = ObserverGains(offset_gain_rad_s_per_m=6.0, heading_gain_per_s=6.0)
    other = ObserverGains(offset_gain_rad_s_per_m=3.0, heading_gain_per_s=6.0)
    controller = BatchObserverController(512, [plain, other] * 256, ROBOT)
    assert len(reads) == 2
    np.testing.assert_array_equal(controller.k_offset[:4], [6.0, 3.0, 6.0, 3.0])
    assert controller.pid.num_robots == 512


def test_executed_duties_move_the_estimate():
    """Told the robot drove other duties than its own (a residual policy), the dead-reckoning follows
    them: turning right moves the line left under the array (e falls); its own duties are the default."""
    same, told, turned = (BatchObserverController(1, GAINS, ROBOT) for _ in range(3))
    for c in (same, told, turned):
        c(np.array([0b00011000]))
    own = same.duties.copy()
    same(np.array([0b00011000]))
    told(np.array([0b00011000]), executed=own)
    np.testing.assert_array_equal(same.estimates(), told.estimates())
    turned(np.array([0b00011000]), executed=np.array([[0.9, 0.3]]))
    for _ in range(5):
        turned(np.array([0b00011000]), executed=np.array([[0.9, 0.3]]))
        same(np.array([0b00011000]))
    assert turned.estimates()[0, 0] < same.estimates()[0, 0] - 1e-3


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"offset_gain_rad_s_per_m": -1.0, "heading_gain_per_s": 1.0}, "offset_gain_rad_s_per_m=-1.0"),
        ({"offset_gain_rad_s_per_m": 1.0, "heading_gain_per_s": True}, "heading_gain_per_s=True"),
        ({"offset_gain_rad_s_per_m": 1.0, "heading_gain_per_s": 1.0, "edge_std_m": 0.0}, "edge_std_m=0.0"),
        ({"offset_gain_rad_s_per_m": 1.0, "heading_gain_per_s": 1.0, "line_width_m": math.nan}, "line_width_m=nan"),
        ({"offset_gain_rad_s_per_m": 1.0, "heading_gain_per_s": 1.0, "wobble": 2}, "unknown observer gain"),
        ({"offset_gain_rad_s_per_m": 1.0, "heading_gain_per_s": 1.0, "pid": {"kp": -2}}, "pid.kp=-2"),
    ],
)
def test_bad_gains_are_named(bad, match):
    with pytest.raises(ValueError, match=match):
        ObserverGains.from_dict(bad)


def test_bad_controller_input_is_named():
    with pytest.raises(ValueError, match="num_robots=0"):
        BatchObserverController(0, GAINS)
    with pytest.raises(ValueError, match="2 gain sets for 3 robots"):
        BatchObserverController(3, [GAINS, GAINS])
    with pytest.raises(ValueError, match=r"readings of shape \(3,\)"):
        BatchObserverController(2, GAINS)(np.zeros(3, dtype=np.int64))


def test_tuning_picks_the_most_routes_inside_the_bar():
    """A 2 x 2 grid on two tuning routes: the chosen candidate is the one with the most routes inside
    the bar (ties: least median worst ratio), computed here candidate by candidate, alone."""
    pytest.importorskip("stable_baselines3")
    from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch
    from linefollow_agents.pid import TUNING_SEEDS

    seeds = list(TUNING_SEEDS[:2])
    grid = {"offset_gain_rad_s_per_m": (3.0, 8.0), "heading_gain_per_s": (4.0, 12.0)}
    result = tune_observer(seeds, grid)
    routes = [f"random:{s}" for s in seeds]
    reference = evaluate_batch(HandCodedPolicy(5), routes)
    keyed = []
    for ke in grid["offset_gain_rad_s_per_m"]:
        for kh in grid["heading_gain_per_s"]:
            g = ObserverGains(offset_gain_rad_s_per_m=ke, heading_gain_per_s=kh, pid=load_pid())
            rows = evaluate_batch(ObserverPolicy(g), routes)
            worst = [worst_ratio(r, f) for r, f in zip(rows, reference, strict=True)]
            keyed.append(((sum(w <= 1 for w in worst), -float(np.median(worst))), (ke, kh)))
    best = max(keyed)[1]
    assert (result["gains"]["offset_gain_rad_s_per_m"], result["gains"]["heading_gain_per_s"]) == best
    assert result["search"]["candidates"] == 4 and len(result["candidates"]["rows"]) == 4


def test_the_shipped_observer_reproduces_its_record():
    """The shipped file: tuned on generated routes below the held-out seeds; its rows on the paper
    routes and the competition tracks re-evaluate to the recorded numbers; 100 held-out routes completed."""
    pytest.importorskip("stable_baselines3")
    from linefollow_agents.evaluate import COMPARISON_ROUTES, HELDOUT_SEEDS, route_rows

    record = json.loads(OBSERVER_FILE.read_text())
    assert record["search"]["seeds"][1] < HELDOUT_SEEDS.start
    assert record["search"]["grid"] == {k: list(v) for k, v in GRID.items()}
    rows = route_rows(ObserverPolicy(load_observer()), COMPARISON_ROUTES)
    assert [r["route"] for r in rows] == [r["route"] for r in record["comparison_routes"]] == list(COMPARISON_ROUTES)
    for now, recorded in zip(rows, record["comparison_routes"], strict=True):
        assert now["completed"] == recorded["completed"]
        for key in ("lateral_rmse_m", "heading_mse_rad2", "rms_wheel_speed_difference_m_s", "mean_speed_m_s"):
            assert now[key] == pytest.approx(recorded[key], rel=1e-9), (now["route"], key)
    assert all(r["completed"] for r in rows[:4])
    assert record["heldout"]["completed"] == record["heldout"]["n"] == 100


def _route2_with_curvature_known(lag_m: float) -> tuple[float, float, float]:
    """Route-2 driven by the shipped observer whose curvature estimate is overwritten before every
    step by the route's true curvature ``lag_m`` behind the array (from the route's pieces, not the
    simulator): (lateral, heading, comfort) over the 5-mode's."""
    from linefollow_agents.evaluate import HandCodedPolicy, evaluate_batch
    from linefollow_env.route import Arc

    robot = default_robot()
    scenario = resolve_scenario("route2")
    pieces, start_m = [], 0.0
    for piece in scenario.route.pieces:  # (from, to, curvature turning right, 1/m)
        if isinstance(piece, Arc):
            length, right = piece.radius_m * abs(piece.angle_rad), -math.copysign(1.0 / piece.radius_m, piece.angle_rad)
        else:
            length, right = piece.length_m, 0.0
        pieces.append((start_m, start_m + length, right))
        start_m += length
    sim = BatchSimulator(scenario.route, robot, 1, scenario.floor)
    sim.reset(np.arange(1), scenario.start)
    controller = BatchObserverController(1, load_observer(), robot)
    for _ in range(10_000):
        if controller.tracking[0]:
            s = sim.progress_m[0] + robot.sensors.offset_m - lag_m
            controller.state[0, 2] = next((k for lo, hi, k in pieces if lo <= s < hi), 0.0)
            controller.covariance[0, 2, :] = controller.covariance[0, :, 2] = 0.0
        out = sim.step(controller(sim.reading.copy()))
        if out["terminated"][0] or out["truncated"][0]:
            break
    metrics, reference = sim.episode_metrics(0), evaluate_batch(HandCodedPolicy(5), ["route2"], robot)[0]
    assert metrics["completed"]
    return tuple(
        metrics[k] / reference[k] for k in ("lateral_rmse_m", "heading_mse_rad2", "rms_wheel_speed_difference_m_s")
    )


def test_route2_needs_the_curvature_within_a_metre():
    """Why Route-2 resists the dominance bar: the observer lacks only the line's curvature, and only
    early enough. Told the true curvature under its array, it is deep inside the box (measured 0.42 /
    0.01 / 0.37); told it 0.5 m late, still inside (0.48 / 0.30 / 0.60); 3 m late, outside on lateral
    (0.79, as its own estimate). A 50 m bend moves the line to the centred band's edge (0.026 m) only
    sqrt(2 x 0.026 x 50) = 1.6 m after it begins (1.1 m from bend to reverse bend): the first evidence
    any controller on the reading gets."""
    lateral, heading, comfort = _route2_with_curvature_known(0.0)
    assert lateral < 0.5 and heading < 0.1 and comfort < 0.5
    lateral, heading, comfort = _route2_with_curvature_known(0.5)
    assert lateral < 0.6 and heading < 0.5 and comfort < 0.8
    lateral, _, _ = _route2_with_curvature_known(3.0)
    assert lateral > 0.7


def test_encoders_reading_the_motor_copys_own_speeds_change_nothing():
    """Wheel speeds equal to the motor copy's: the dead-reckoning is the same, every gain estimate
    stays 1 and the duties are the motor-model observer's, bit for bit."""
    rng = np.random.default_rng(5)
    sequence = rng.choice([0, 0b00011000, 0b00001000, 0b00010000, 0b00001100, 0b00110000], size=(80, 2))
    plain, encoders = BatchObserverController(2, GAINS, ROBOT), BatchObserverController(2, GAINS, ROBOT)
    speeds = None
    for step in sequence:
        np.testing.assert_array_equal(encoders(step, wheel_speeds_m_s=speeds), plain(step))
        speeds = ROBOT.wheel_radius_m * wheel_speeds_rad_s(plain.motor.step(plain.motor_state.copy(), plain.duties))
    np.testing.assert_array_equal(encoders.wheel_gain, np.ones((2, 2)))


def _drive_with_encoders(seed: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Route-2 on a robot whose wheels differ (5 % spread): the observer's wheel-gain estimates
    after ``steps`` and the simulator's gain factors."""
    from linefollow_env.vector import LineFollowVectorEnv

    env = LineFollowVectorEnv(
        1, route="route2", action_mode="pwm", observation_mode="reading+speeds", randomize={"motor_gain_spread": 0.05}
    )
    observation, _ = env.reset(seed=seed)
    policy = ObserverPolicy(load_observer(), encoders=True)
    policy.begin(observation)
    for _ in range(steps):
        actions = policy.act()
        observation, *_ = env.step(actions)
        policy.observe(actions, observation)
    return policy._controller.wheel_gain[0], env.sim.wheel_gain_scale[0]


@pytest.mark.parametrize("seed", [0, 1])
def test_encoders_learn_each_wheels_gain(seed):
    """The measured-to-modelled speed ratio finds the simulator's own wheel-gain factors (drawn
    by the domain randomisation) within 0.1 % in 6 s of driving."""
    estimate, truth = _drive_with_encoders(seed, 300)
    assert np.abs(truth - 1.0).max() > 0.005  # the wheels do differ
    np.testing.assert_allclose(estimate, truth, rtol=1e-3)


def test_encoders_keep_the_nominal_errors_on_unmatched_wheels():
    """Route-2, four robots with 5 % wheel-gain spread: on its encoders the observer drives them as
    the nominal robot (heading mean square 1.18x its nominal, comfort 1.01x), the motor-model observer
    does not (2.05x, 1.23x)."""
    from linefollow_agents.evaluate import evaluate_batch
    from linefollow_agents.robustness import evaluate_randomized

    spread = {"motor_gain_spread": 0.05}
    for encoders, heading_bound, comfort_bound in ((True, 1.35, 1.1), (False, None, None)):
        policy = ObserverPolicy(load_observer(), encoders=encoders)
        nominal = evaluate_batch(policy, ["route2"])[0]
        (varied,) = evaluate_randomized(policy, ["route2"], spread, episodes=4)
        heading = varied["median_heading_mse_rad2"] / nominal["heading_mse_rad2"]
        comfort = varied["median_rms_wheel_speed_difference_m_s"] / nominal["rms_wheel_speed_difference_m_s"]
        if encoders:
            assert varied["completed"] == 4 and heading < heading_bound and comfort < comfort_bound
        else:
            assert heading > 1.6 and comfort > 1.15


def test_wheel_gain_estimates_stay_in_their_bounds():
    """Encoders that contradict the model (a wheel running backwards, or stalled, against its duty)
    move the gain estimates only as far as WHEEL_GAIN_BOUNDS; the duties stay finite PWM values."""
    from linefollow_agents.observer import WHEEL_GAIN_BOUNDS

    controller = BatchObserverController(2, GAINS, ROBOT)
    controller(np.array([24, 24]))
    for _ in range(500):
        duties = controller(np.array([24, 24]), wheel_speeds_m_s=np.array([[-0.9, 0.9], [0.0, 5.0]]))
    assert np.isfinite(duties).all() and np.abs(duties).max() <= 1.0
    low, high = WHEEL_GAIN_BOUNDS
    assert ((controller.wheel_gain >= low) & (controller.wheel_gain <= high)).all()
    # backwards and stalled: at the lower bound; five times the cruise speed: at the upper one
    np.testing.assert_allclose(controller.wheel_gain[[0, 1, 1], [0, 0, 1]], [low, low, high], rtol=1e-6)


def test_bad_wheel_speeds_are_named():
    controller = BatchObserverController(2, GAINS, ROBOT)
    with pytest.raises(ValueError, match=r"wheel_speeds_m_s of shape \(2,\) are invalid"):
        controller(np.array([24, 24]), wheel_speeds_m_s=np.zeros(2))
    with pytest.raises(ValueError, match="expected finite"):
        controller(np.array([24, 24]), wheel_speeds_m_s=np.array([[0.9, np.nan], [0.9, 0.9]]))
