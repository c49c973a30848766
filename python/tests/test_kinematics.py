"""Kinematics from numpy: batched forward maps agree with single states, with each other and with finite
differences of themselves; the inverse maps invert them; bad arrays and states are errors that say which."""

import numpy as np
import pytest

import wholearm as wa

ROBOTS = ["air-octor", "octarm", "octarm4"]


def load(robots, name):
    return wa.Robot.from_file(robots / f"{name}.toml")


def random_shapes(robot, count, rng, curvature=0.8):
    """Shapes inside the shape limits (lengths across their range, curvature up to `curvature` of the max); the
    drive need not be able to take them all."""
    lengths = robot.length_limits
    s = lengths[:, 0] + rng.random((count, robot.n_sections)) * (lengths[:, 1] - lengths[:, 0])
    kappa = curvature * rng.random((count, robot.n_sections)) * robot.max_curvature
    phi = rng.uniform(-np.pi, np.pi, (count, robot.n_sections))
    return np.stack([s, kappa * np.cos(phi), kappa * np.sin(phi)], axis=-1)


def feasible(robot, count, rng, curvature=0.8):
    """`count` states the robot can take: (shapes, actuator values)."""
    return robot.sample(count, seed=int(rng.integers(1 << 32)), curvature=curvature)


def test_samples_are_states_the_robot_can_take_and_repeat_by_seed(robots):
    robot = load(robots, "octarm")
    shapes, q = robot.sample(300, seed=9)
    assert shapes.shape == (300, 3, 3) and q.shape == (300, 9)
    lo, hi = robot.travel_limits.T
    assert ((q >= lo) & (q <= hi)).all()
    np.testing.assert_allclose(robot.actuators(shapes), q, atol=1e-6)
    kappa = np.hypot(shapes[..., 1], shapes[..., 2])
    assert (kappa <= robot.max_curvature + 1e-12).all() and kappa.max() > 0.5 * robot.max_curvature.max()
    again, _ = robot.sample(300, seed=9)
    np.testing.assert_array_equal(again, shapes)
    assert not np.array_equal(robot.sample(300, seed=10)[0], shapes)
    with pytest.raises(ValueError, match="curvature = 2"):
        robot.sample(5, curvature=2.0)


@pytest.mark.parametrize("name", ROBOTS)
def test_shapes_and_actuators_invert_each_other_over_a_batch(robots, name):
    robot = load(robots, name)
    shapes = random_shapes(robot, 500, np.random.default_rng(1))
    q = robot.actuators(shapes, on_invalid="nan")
    ok = ~np.isnan(q).any(axis=1)
    assert ok.sum() > 100, "most in-limit shapes map to actuator values"
    back = robot.shapes(q[ok])
    np.testing.assert_allclose(back, shapes[ok], atol=1e-9)
    assert q.shape == (500, robot.n_actuators) and back.shape == (ok.sum(), robot.n_sections, 3)


@pytest.mark.parametrize("name", ROBOTS)
def test_a_batch_is_the_same_as_its_states_one_at_a_time(robots, name):
    robot = load(robots, name)
    _, q = feasible(robot, 40, np.random.default_rng(2), curvature=0.5)
    batch = robot.pose(q)
    for i in range(len(q)):
        np.testing.assert_array_equal(robot.pose(q[i]), batch[i])
    assert batch.shape == (40, 4, 4)
    # Leading shapes are kept: (4, 10, m) in, (4, 10, 4, 4) out.
    assert robot.pose(q.reshape(4, 10, -1)).shape == (4, 10, 4, 4)
    np.testing.assert_array_equal(robot.position(q), batch[:, :3, 3])
    np.testing.assert_array_equal(robot.pose(shapes=robot.shapes(q)), batch)


def test_home_is_straight_up_and_finite_through_straight(robots):
    robot = load(robots, "octarm")
    home = robot.home_shapes()
    tip = robot.pose(shapes=home)
    np.testing.assert_allclose(tip[:3, 3], [0, 0, home[:, 0].sum()], atol=1e-12)
    np.testing.assert_allclose(tip[:3, :3], np.eye(3), atol=1e-12)
    J = robot.jacobian(shapes=home, wrt="shapes")
    assert np.isfinite(J).all() and np.abs(J).max() > 0
    np.testing.assert_allclose(robot.shapes(robot.home_actuators()), home, atol=1e-9)


def test_backbone_runs_from_the_base_to_the_tip(robots):
    robot = load(robots, "air-octor")
    shapes, _ = feasible(robot, 20, np.random.default_rng(3), curvature=0.6)
    pts = robot.backbone(shapes=shapes, per_section=5)
    assert pts.shape == (20, 1 + 5 * robot.n_sections, 3)
    np.testing.assert_allclose(pts[:, 0], 0.0, atol=1e-15)
    np.testing.assert_allclose(pts[:, -1], robot.position(shapes=shapes), atol=1e-12)
    np.testing.assert_allclose(pts[:, 5], robot.position(shapes=shapes, section=0), atol=1e-12)
    # Consecutive points are one chord of an arc apart: never more than the arc length between them.
    step = np.linalg.norm(np.diff(pts, axis=1), axis=-1)
    arc = np.repeat(shapes[:, :, 0] / 5, 5, axis=1)
    assert (step <= arc + 1e-12).all()


@pytest.mark.parametrize("name", ["air-octor", "octarm"])
@pytest.mark.parametrize("section,fraction", [(None, 1.0), (0, 0.5), (-1, 0.25)])
def test_jacobians_match_finite_differences(robots, name, section, fraction):
    robot = load(robots, name)
    rng = np.random.default_rng(4)
    shapes, q = feasible(robot, 5, rng, curvature=0.5)
    J = robot.jacobian(q, section=section, fraction=fraction)
    Js = robot.jacobian(shapes=shapes, section=section, fraction=fraction, wrt="shapes")
    assert J.shape == (5, 6, robot.n_actuators) and Js.shape == (5, 6, 3 * robot.n_sections)
    h = 1e-7 * np.abs(q).max(axis=1, keepdims=True)
    for j in range(robot.n_actuators):
        dq = np.zeros_like(q)
        dq[:, j] = h[:, 0]
        plus = robot.position(q + dq, section=section, fraction=fraction)
        minus = robot.position(q - dq, section=section, fraction=fraction)
        fd = (plus - minus) / (2 * h)
        np.testing.assert_allclose(J[:, :3, j], fd, rtol=1e-4, atol=1e-6 * np.abs(J[:, :3]).max())
    flat = shapes.reshape(5, -1)
    for j in range(flat.shape[1]):
        d = np.zeros_like(flat)
        d[:, j] = 1e-7
        plus = robot.position(shapes=(flat + d).reshape(shapes.shape), section=section, fraction=fraction)
        minus = robot.position(shapes=(flat - d).reshape(shapes.shape), section=section, fraction=fraction)
        np.testing.assert_allclose(Js[:, :3, j], (plus - minus) / 2e-7, rtol=1e-5, atol=1e-7)


def test_lists_are_accepted_and_wrong_shapes_are_named(robots):
    robot = load(robots, "air-octor")
    q = robot.home_actuators()
    np.testing.assert_array_equal(robot.pose(list(q)), robot.pose(q))
    with pytest.raises(ValueError, match=r"actuators: shape \[5\] must end in \[6\]"):
        robot.pose(np.zeros(5))
    with pytest.raises(ValueError, match="either actuator values"):
        robot.pose(q, shapes=robot.home_shapes())
    with pytest.raises(ValueError, match="section = 7"):
        robot.pose(q, section=7)
    with pytest.raises(ValueError, match="fraction = 1.5"):
        robot.pose(q, fraction=1.5)
    with pytest.raises(ValueError, match="on_invalid"):
        robot.pose(q, on_invalid="ignore")
    with pytest.raises(ValueError, match="wrt"):
        robot.jacobian(q, wrt="joints")


def test_an_unphysical_state_raises_naming_it_or_is_nan(robots):
    robot = load(robots, "air-octor")
    q = np.tile(robot.home_actuators(), (4, 1))
    q[2, 0] = np.nan
    q[3, 1] += 0.5  # one cable far longer than its siblings: no shape gives it
    with pytest.raises(ValueError, match=r"state 2 \(flat index\)"):
        robot.pose(q)
    out = robot.position(q, on_invalid="nan")
    assert np.isfinite(out[:2]).all() and np.isnan(out[2:]).all()
    bad = robot.home_shapes()
    bad[1, 0] = -0.1
    with pytest.raises(ValueError, match="section 1"):
        robot.actuators(bad)


@pytest.mark.parametrize("name", ROBOTS)
def test_inverse_kinematics_reaches_what_forward_kinematics_reached(robots, name):
    robot = load(robots, name)
    rng = np.random.default_rng(5)
    for shapes in feasible(robot, 4, rng, curvature=0.6)[0]:
        goal = robot.position(shapes=shapes)
        ik = robot.inverse_kinematics(goal)
        assert ik.reached, (name, ik, ik.reason)
        assert ik.reason is None and ik.violation <= 1e-6
        np.testing.assert_allclose(robot.position(ik.actuators), goal, atol=2e-4)
        lo, hi = robot.travel_limits.T
        assert ((ik.actuators >= lo) & (ik.actuators <= hi)).all()


def test_inverse_kinematics_of_a_pose_and_of_a_mid_point(robots):
    robot = load(robots, "air-octor")
    shapes = feasible(robot, 1, np.random.default_rng(6), curvature=0.5)[0][0]
    T = robot.pose(shapes=shapes)
    ik = robot.inverse_kinematics(T[:3, 3], T[:3, :3])
    assert ik.reached and ik.rotation_error < 1e-3, ik
    mid = robot.position(shapes=shapes, section=0, fraction=0.5)
    ik = robot.inverse_kinematics(mid, section=0, fraction=0.5)
    assert ik.reached and np.linalg.norm(robot.position(ik.actuators, section=0, fraction=0.5) - mid) < 2e-4


def test_inverse_kinematics_says_why_it_cannot_reach(robots):
    robot = load(robots, "air-octor")
    far = [0.0, 0.0, robot.length_limits[:, 1].sum() + 0.3]
    ik = robot.inverse_kinematics(far, starts=2)
    assert not ik.reached and ik.starts == 2
    assert ik.reason.startswith("cannot reach:") and abs(ik.position_error - 0.3) < 0.01
    with pytest.raises(ValueError, match="rotation"):
        robot.inverse_kinematics(far, 2 * np.eye(3))
