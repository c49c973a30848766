"""The controller from Python: a closed loop on the ideal plant reaches its target around an obstacle; every
tick's rates are finite and within the limits whatever comes in; the allocation-free tick allocates nothing in
Python; configuration errors name the key and the value."""

import sys

import numpy as np
import pytest

import wholearm as wa


@pytest.fixture
def octarm(robots):
    return wa.Robot.from_file(robots / "octarm.toml")


def within_limits(robot, q, rates, dt):
    lo, hi = robot.travel_limits.T
    nxt = q + dt * rates
    return (np.abs(rates) <= robot.rate_limits * (1 + 1e-9)).all() and (
        ((nxt >= lo - 1e-9) & (nxt <= hi + 1e-9)) | (np.abs(rates) == 0)
    ).all()


def test_a_loop_reaches_its_target_and_keeps_clear_of_a_ball(octarm):
    # No solver time limit: the loop's result does not depend on the machine's load.
    ctl = wa.Controller(octarm, {"collision": {"safe_distance": 0.01}, "solver.time_limit": float("inf")})
    obstacles = wa.Obstacles()
    obstacles.add_sphere(0.04, [0.10, 0.0, 0.75], name="ball")
    target = np.array([0.25, 0.0, 0.85])
    command = wa.Command.position(target)
    q = octarm.home_actuators()
    dt = 0.002
    clearance = []
    for _ in range(3000):
        rates, status, diag = ctl.tick(q, dt, command, obstacles)
        assert within_limits(octarm, q, rates, dt), status
        assert status in wa.STATUS_NAMES
        d = wa.diagnostics_dict(diag)
        if np.isfinite(d["min_clearance"]):
            clearance.append(d["min_clearance"])
        q = q + dt * rates
    assert np.linalg.norm(octarm.position(q) - target) < 0.01
    # The body passes the ball: the collision rows were active, and it kept its safe distance (less the
    # linearisation's small overshoot).
    assert clearance and min(clearance) > 0.0095, min(clearance)
    assert len(obstacles) == 1 and obstacles.names == ["ball"]


def test_bad_inputs_are_a_status_with_finite_holding_rates(octarm):
    ctl = wa.Controller(octarm)
    q = octarm.home_actuators()
    command = wa.Command.position([0.2, 0.0, 0.9])
    for bad_q, dt in [(np.full_like(q, np.nan), 0.002), (q, -1.0), (q, np.inf), (q * 1e6, 0.002)]:
        rates, status, _ = ctl.tick(bad_q, dt, command)
        assert status == "invalid_input", (bad_q[:1], dt, status)
        assert np.isfinite(rates).all() and (np.abs(rates) <= octarm.rate_limits).all()
    with pytest.raises(ValueError, match="measured"):
        ctl.tick(q[:4], 0.002, command)


def test_random_commands_and_states_never_leave_the_limits(octarm):
    rng = np.random.default_rng(7)
    ctl = wa.Controller(octarm)
    lo, hi = octarm.travel_limits.T
    out = np.zeros(octarm.n_actuators)
    diag = np.zeros(len(wa.TELEMETRY_FIELDS))
    obstacles = wa.Obstacles()
    obstacles.add_box([0.05, 0.05, 0.05], [0.2, 0.1, 0.6])
    for k in range(300):
        q = lo + rng.random(octarm.n_actuators) * (hi - lo)
        kind = k % 3
        if kind == 0:
            cmd = wa.Command.position(rng.uniform(-1, 1, 3))
        elif kind == 1:
            cmd = wa.Command.twist(rng.normal(size=3), rng.normal(size=3))
        else:
            cmd = wa.Command().with_shape(int(rng.integers(0, 3)), kappa=float(rng.uniform(0, 3)), phi=1.0)
        status = ctl.tick_into(q, 0.002, out, diag, cmd, obstacles)
        assert status in wa.STATUS_NAMES
        assert within_limits(octarm, q, out, 0.002), (k, status)
        assert np.isfinite(diag[[wa.TELEMETRY_FIELDS.index("tick_time")]]).all()


def test_tick_into_allocates_nothing_in_python(octarm):
    import tracemalloc

    ctl = wa.Controller(octarm)
    q = octarm.home_actuators()
    out = np.zeros(octarm.n_actuators)
    diag = np.zeros(len(wa.TELEMETRY_FIELDS))
    command = wa.Command.position([0.2, 0.0, 0.9])
    for _ in range(50):  # warm up: the interned status strings, numpy's borrow tracking
        ctl.tick_into(q, 0.002, out, diag, command)
        ctl.tick(q, 0.002, command)

    def peak_growth(tick):
        """How far above its start Python's traced memory rose over 200 ticks (an allocation freed again still
        raises the peak)."""
        tracemalloc.start()
        tracemalloc.reset_peak()
        start, _ = tracemalloc.get_traced_memory()
        for _ in range(200):
            tick()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return peak - start

    loop = peak_growth(lambda: None)  # what the measuring loop itself costs
    into = peak_growth(lambda: ctl.tick_into(q, 0.002, out, diag, command))
    allocating = peak_growth(lambda: ctl.tick(q, 0.002, command))
    # `tick` makes two arrays a tick (about 0.3 kB of data and their headers); `tick_into` none (a one-off few
    # dozen bytes may appear as the tracer starts).
    assert into <= loop + 64 and allocating >= loop + 200, (loop, into, allocating)
    before = sys.getallocatedblocks()
    for _ in range(2000):
        ctl.tick_into(q, 0.002, out, diag, command)
    assert sys.getallocatedblocks() - before < 20
    with pytest.raises(ValueError, match="out: 3 values, needs 9"):
        ctl.tick_into(q, 0.002, np.zeros(3), diag, command)


def test_outputs_are_checked_before_the_tick(octarm):
    ctl = wa.Controller(octarm)
    q = octarm.home_actuators()
    diag = np.zeros(len(wa.TELEMETRY_FIELDS))
    command = wa.Command.position([0.2, 0.0, 0.9])
    ctl.tick(q, 0.002, command)
    first = ctl.diagnostics()["tick_time"]  # measured inside Rust: a new tick would not repeat it to the ns
    frozen = np.zeros(octarm.n_actuators)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="out"):
        ctl.tick(q, 0.002, command, out=frozen)
    with pytest.raises(ValueError, match="out"):
        ctl.tick_into(q, 0.002, q, diag, command)  # the measured array as the output: refused, not aliased
    # No tick was taken: the last telemetry is still the first tick's.
    assert ctl.diagnostics()["tick_time"] == first


def test_the_tick_writes_into_given_arrays(octarm):
    ctl = wa.Controller(octarm)
    q = octarm.home_actuators()
    out = np.full(octarm.n_actuators, 7.0)
    diag = np.zeros(len(wa.TELEMETRY_FIELDS))
    rates, status, d = ctl.tick(q, 0.002, wa.Command.position([0.2, 0.0, 0.9]), out=out, diagnostics=diag)
    assert rates is out and d is diag and np.abs(out).max() > 0 and not (out == 7.0).any()
    assert ctl.diagnostics()["iterations"] == diag[wa.TELEMETRY_FIELDS.index("iterations")] > 0


def test_a_pose_command_turns_the_tip(robots):
    robot = wa.Robot.from_file(robots / "air-octor.toml")
    ik = robot.inverse_kinematics([0.15, 0.1, 0.6], starts=4)
    assert ik.reached, ik.reason
    goal = robot.pose(ik.actuators)
    ctl = wa.Controller(robot, {"solver.time_limit": float("inf")})
    command = wa.Command.pose(goal[:3, 3], goal[:3, :3])
    assert command.kind == "pose"
    q = robot.home_actuators()
    for _ in range(4000):
        rates, _, _ = ctl.tick(q, 0.002, command)
        q = q + 0.002 * rates
    T = robot.pose(q)
    assert np.linalg.norm(T[:3, 3] - goal[:3, 3]) < 0.005
    angle = np.arccos(np.clip((np.trace(T[:3, :3].T @ goal[:3, :3]) - 1) / 2, -1, 1))
    assert angle < 0.05, angle


def test_config_errors_name_the_key_and_value(octarm):
    with pytest.raises(ValueError, match=r'unknown key "collision.safe_dist"'):
        wa.Controller(octarm, {"collision": {"safe_dist": 0.01}})
    with pytest.raises(ValueError, match=r"collision.influence_distance = 0.001 must be finite and greater"):
        wa.Controller(octarm, {"collision.influence_distance": 0.001})
    with pytest.raises(ValueError, match="fallback"):
        wa.Controller(octarm, {"fallback": "panic"})
    with pytest.raises(ValueError, match="must be a number"):
        wa.Controller(octarm, {"deadline": "soon"})
    assert "sensing.margin" in wa.Controller.CONFIG_KEYS
    wa.Controller(octarm, {"fallback": "hold", "sensing": {"on_silent": "model"}, "deadline": 0.004})


def test_a_tip_tracker_reading_corrects_the_model(octarm):
    """A tracker that sees the tip 1 cm off the model: the controller reports the model error, and a position task
    then measures its error on the sensed tip (so the arm moves by the offset)."""
    ctl = wa.Controller(octarm)
    q = octarm.home_actuators()
    seen = octarm.pose(q)
    seen[0, 3] += 0.01
    target = octarm.position(q)
    command = wa.Command.position(target)
    for k in range(300):
        rates, status, diag = ctl.tick(q, 0.002, command, time=k * 0.002, tip_reading=(k * 0.002, seen))
    d = wa.diagnostics_dict(diag)
    assert abs(d["tip_model_error"] - 0.01) < 1e-6 and d["tip_sensor_age"] == 0.0
    assert np.abs(rates).max() > 0, "the sensed tip is 1 cm off the target: the arm moves"
    with pytest.raises(ValueError, match="tip_reading pose"):
        ctl.tick(q, 0.002, command, tip_reading=(0.0, np.eye(3)))


def test_hostile_arguments_are_errors_naming_them(octarm):
    obstacles = wa.Obstacles()
    with pytest.raises(ValueError, match="radius"):
        obstacles.add_sphere(-1.0, [0, 0, 0])
    with pytest.raises(ValueError, match="position"):
        obstacles.add_sphere(0.1, [np.nan, 0, 0])
    with pytest.raises(ValueError, match="rotation"):
        obstacles.add_box([0.1, 0.1, 0.1], [0, 0, 0], np.ones((3, 3)))
    with pytest.raises(ValueError, match="index = 3"):
        obstacles.set_pose(3, [0, 0, 0])
    with pytest.raises(ValueError, match="more than 100000000"):
        octarm.sample(10**12)
    with pytest.raises(ValueError, match="per_section"):
        octarm.backbone(octarm.home_actuators(), per_section=10**9)
    with pytest.raises(ValueError, match="starts = 0"):
        octarm.inverse_kinematics([0.1, 0.0, 0.8], starts=0)
    with pytest.raises(ValueError, match="non-negative integer"):
        wa.Controller(octarm, {"collision.capsules_per_section": 10**30})
    with pytest.raises(OverflowError):
        wa.Command().with_shape(-1)


def test_a_panic_inside_rust_is_an_exception_and_poisons_the_controller(octarm):
    ctl = wa.Controller(octarm)
    q = octarm.home_actuators()
    ctl.tick(q, 0.002)
    ctl._panic_next_tick()
    with pytest.raises(wa.WholearmError, match="internal error in wholearm"):
        ctl.tick(q, 0.002)
    out, diag = np.zeros(octarm.n_actuators), np.zeros(len(wa.TELEMETRY_FIELDS))
    with pytest.raises(wa.WholearmError, match="not used again"):
        ctl.tick_into(q, 0.002, out, diag)
    # Another controller is untouched.
    assert wa.Controller(octarm).tick(q, 0.002)[1] == "ok"


def test_a_shape_sensor_reading_is_compared_with_the_model(octarm):
    ctl = wa.Controller(octarm)
    q = octarm.home_actuators()
    at = np.array([[s, f] for s in range(3) for f in (0.5, 1.0)])
    positions = np.stack([octarm.position(q, section=int(s), fraction=f) for s, f in at])
    positions[:, 0] += 0.01
    for k in range(100):
        _, status, diag = ctl.tick(q, 0.002, time=k * 0.002, shape_reading=(k * 0.002, at, positions))
    d = wa.diagnostics_dict(diag)
    assert abs(d["shape_model_error"] - 0.01) < 1e-6 and d["shape_sensor_age"] == 0.0, d
    out, dg = np.zeros(octarm.n_actuators), np.zeros(len(wa.TELEMETRY_FIELDS))
    ctl.tick_into(q, 0.002, out, dg, time=1.0, shape_reading=(1.0, at, positions))
    assert dg[wa.TELEMETRY_FIELDS.index("shape_sensor_age")] == 0.0
    with pytest.raises(ValueError, match="at most 64"):
        ctl.tick(q, 0.002, shape_reading=(0.0, np.zeros((65, 2)), np.zeros((65, 3))))
    with pytest.raises(ValueError, match="section 5"):
        ctl.tick(q, 0.002, shape_reading=(0.0, [[5, 0.5]], [[0, 0, 0]]))
    with pytest.raises(ValueError, match="1 rows and positions 2"):
        ctl.tick(q, 0.002, shape_reading=(0.0, [[0, 0.5]], np.zeros((2, 3))))


def sphere_points(centre, radius, count, seed=0):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(count, 3))
    return np.asarray(centre) + radius * d / np.linalg.norm(d, axis=1, keepdims=True)


def test_a_point_cloud_is_kept_clear_of_and_refreshed_in_place(octarm):
    """A depth sensor's view of a ball as 2000 points: the arm keeps its safe distance from the points as from the
    ball; a new frame (the ball moved away) is swapped in without allocating, and frames beyond the capacity or
    with non-finite points are refused or counted."""
    ctl = wa.Controller(octarm, {"collision": {"safe_distance": 0.01}, "solver.time_limit": float("inf")})
    obstacles = wa.Obstacles()
    k = obstacles.add_cloud(sphere_points([0.10, 0.0, 0.75], 0.04, 2000), capacity=4000, name="depth")
    assert k == 0 and obstacles.cloud_len(0) == (2000, 0) and "1 point clouds" in repr(obstacles)
    target = np.array([0.25, 0.0, 0.85])
    command = wa.Command.position(target)
    q = octarm.home_actuators()
    clearance = []
    for _ in range(3000):
        rates, status, diag = ctl.tick(q, 0.002, command, obstacles)
        d = wa.diagnostics_dict(diag)
        if np.isfinite(d["min_clearance"]):
            clearance.append(d["min_clearance"])
        q = q + 0.002 * rates
    assert np.linalg.norm(octarm.position(q) - target) < 0.01
    assert clearance and min(clearance) > 0.0095, min(clearance)
    # At the end every backbone point is clear of every cloud point by its section's body radius and the point
    # radius (5 mm): the model's surface does not touch the cloud's balls.
    pts = sphere_points([0.10, 0.0, 0.75], 0.04, 2000)
    body = octarm.backbone(q, per_section=20)[1:]
    radius = np.repeat(octarm.body_radii, 20)
    gap = np.linalg.norm(body[:, None, :] - pts[None, :, :], axis=-1).min(axis=1) - radius - 0.005
    assert gap.min() > 0.0, gap.min()
    far = sphere_points([2.0, 2.0, 2.0], 0.04, 3000, seed=1)
    obstacles.set_cloud(0, far)
    assert obstacles.cloud_len(0) == (3000, 0)
    ctl.tick(q, 0.002, command, obstacles)
    assert not np.isfinite(ctl.diagnostics()["min_clearance"]), "nothing near once the ball has moved away"
    with pytest.raises(ValueError, match="4000"):
        obstacles.set_cloud(0, np.zeros((4001, 3)))
    bad = far.copy()
    bad[:5] = np.nan
    obstacles.set_cloud(0, bad)
    assert obstacles.cloud_len(0) == (2995, 5)
    with pytest.raises(ValueError, match="index = 1"):
        obstacles.set_cloud(1, far)


def test_the_controllers_tip_pose_is_the_robots(octarm):
    q = octarm.sample(3, seed=4)[1]
    ctl = wa.Controller(octarm)
    for row in q:
        np.testing.assert_array_equal(ctl.tip_pose(row), octarm.pose(row))
    with pytest.raises(ValueError, match="one state"):
        ctl.tip_pose(q)
