//! Sensors through the C ABI: a tick with a tip and a shape reading gives, bit for bit, the rates the Rust
//! controller gives with the same readings; bad sensor input is a documented code (structure) or the controller's
//! `sensor_rejected` fault (values), never a NaN rate; the sensing settings and the contact allowance reach the
//! controller.

use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use wholearm::control::telemetry::Telemetry;
use wholearm::control::{
    Command, Controller, ControllerConfig, FaultSet, Input, PositionTarget, SensedPoint, Sensors, ShapeReading,
    TipCommand, TipReading,
};
use wholearm::ffi::*;
use wholearm::kinematics::BackbonePoint;
use wholearm::robot::{ArmState, Robot};
use wholearm::world::ObstacleSet;

const OCTARM: &str = "scenarios/robots/octarm.toml";
const DT: f64 = 0.002;

fn new_c(config: Option<&WaConfig>) -> Result<*mut WaController, (i32, String)> {
    let path = CString::new(OCTARM).unwrap();
    let mut c = null_mut();
    let config = config.map_or(null(), |c| c as *const WaConfig);
    match unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), config, &mut c) } {
        WA_OK => Ok(c),
        code => Err((code, last_error(null()))),
    }
}

fn last_error(c: *const WaController) -> String {
    let mut buf = [0 as c_char; 512];
    unsafe { wa_last_error(c, buf.as_mut_ptr(), buf.len()) };
    unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned()
}

fn tick(
    c: *mut WaController,
    q: &[f64],
    time: f64,
    sensors: Option<&WaSensors>,
    rates: &mut [f64],
    d: &mut WaDiagnostics,
) -> i32 {
    let sensors = sensors.map_or(null(), |s| s as *const WaSensors);
    unsafe { wa_tick(c, q.as_ptr(), q.len(), time, DT, DT, sensors, rates.as_mut_ptr(), rates.len(), d) }
}

/// A controller's arm at home, asked for a tip position 10 cm off: its actuator values and its tip pose.
fn at_home_with_a_goal(c: *mut WaController) -> (Vec<f64>, WaPose) {
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    assert_eq!(unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) }, WA_OK);
    let goal = [0.05, -0.1, 0.95];
    assert_eq!(unsafe { wa_set_tip_position(c, goal.as_ptr()) }, WA_OK);
    let mut tip = WaPose::default();
    assert_eq!(unsafe { wa_tip_pose(c, q.as_ptr(), m, &mut tip) }, WA_OK);
    (q, tip)
}

/// The pose wholearm makes of a C pose (the quaternion x, y, z, w, normalised).
fn rust_pose(p: &WaPose) -> Isometry3<f64> {
    let [x, y, z, w] = p.quaternion;
    Isometry3::from_parts(
        Translation3::from(Vector3::from(p.position)),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

/// The arm's sag in this test's "true" arm: 2 cm down at the tip, growing with σ along the backbone.
fn sag(sigma: f64, sections: f64) -> Vector3<f64> {
    Vector3::new(0.004, 0.0, -0.02) * (sigma / sections).powi(2)
}

/// The same readings, the same command and the same measurements on both paths: every rate and every telemetry
/// field (but the wall-clock times and the deadline flag) is the same to the bit, tick after tick, while the readings change the
/// estimate (a tracker every 5 ticks, 4 ms late; a shape reading of four points every 10 ticks, 8 ms late).
#[test]
fn the_c_path_gives_the_rust_paths_rates_with_the_same_readings() {
    let robot = Robot::from_file(OCTARM).unwrap();
    let n = robot.section_count();
    // No wall-clock limit on the solver (a solve cut short on a busy machine would differ between the paths).
    let mut config = ControllerConfig::default();
    config.solver.time_limit = f64::INFINITY;
    let mut rust = Controller::new(robot.clone(), config).unwrap();
    let mut out = rust.output();
    let c = new_c(Some(&WaConfig { solver_time_limit: f64::INFINITY, ..WaConfig::default() })).unwrap();
    let goal = [0.05, -0.1, 0.95];
    assert_eq!(unsafe { wa_set_tip_position(c, goal.as_ptr()) }, WA_OK);
    let command = Command { tip: TipCommand::Position(PositionTarget::new(Vector3::from(goal))), ..Command::default() };
    let obstacles = ObstacleSet::new();

    let mut model = ArmState::new(&robot).unwrap();
    let mut q = model.actuators().to_vec();
    let mut rates = vec![0.0; q.len()];
    let mut d = WaDiagnostics::default();
    let mut c_shape = [WaShapePoint::default(); 4];
    let mut rust_shape =
        [SensedPoint { at: BackbonePoint { section: 0, fraction: 0.0 }, position: Vector3::zeros() }; 4];
    let mut sensors = WaSensors::default();
    let mut rejected_or_silent = 0;
    let mut largest_correction: f64 = 0.0;
    for k in 0..300 {
        let t = k as f64 * DT;
        model.set_actuators(&robot, &q).unwrap();
        let chain = model.chain();
        if k % 5 == 0 {
            // The tracker's sample of the true tip, delivered with 4 ms of latency (the model 2 ticks ago is close
            // enough for a test: both paths get the same numbers).
            let tip = wholearm::world::convert::to_isometry(chain.tip());
            let (p, r) = (tip.translation.vector + sag(n as f64, n as f64), tip.rotation);
            sensors.has_tip = 1;
            sensors.tip = WaPose { position: p.into(), quaternion: [r.i, r.j, r.k, r.w] };
            sensors.tip_time = t - 0.004;
        }
        if k % 10 == 0 {
            for (i, (cp, rp)) in c_shape.iter_mut().zip(rust_shape.iter_mut()).enumerate() {
                let at = BackbonePoint { section: i * n / 4, fraction: if i % 2 == 0 { 0.5 } else { 1.0 } };
                let sigma = at.section as f64 + at.fraction;
                let position = chain.point(at).translation.vector + sag(sigma, n as f64);
                *cp = WaShapePoint { section: at.section as u32, fraction: at.fraction, position: position.into() };
                *rp = SensedPoint { at, position };
            }
            (sensors.shape, sensors.shape_count, sensors.shape_time) = (c_shape.as_ptr(), c_shape.len(), t - 0.008);
        }
        let code = tick(c, &q, t, Some(&sensors), &mut rates, &mut d);
        assert!(code >= 0, "tick {k}: code {code}: {}", last_error(c));

        let readings = Sensors {
            tip: Some(TipReading { pose: rust_pose(&sensors.tip), time: sensors.tip_time }),
            shape: Some(ShapeReading { points: &rust_shape, time: sensors.shape_time }),
        };
        let input = Input::new(&q, DT, &command, &obstacles).elapsed(DT).at(t).sensors(readings);
        rust.tick(&input, &mut out);

        for (i, (a, b)) in rates.iter().zip(&out.rates).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "tick {k}, rate {i}: C {a}, Rust {b}");
        }
        let mut expected = diagnostics(code, &out.diagnostics);
        (expected.solve_time, expected.tick_time, expected.deadline_exceeded) =
            (d.solve_time, d.tick_time, d.deadline_exceeded);
        assert_eq!(format!("{d:?}"), format!("{expected:?}"), "tick {k}");
        let t = Telemetry::of(&out.diagnostics);
        assert_eq!(d.tip_model_error.to_bits(), t.tip_model_error.to_bits());
        rejected_or_silent += (out.diagnostics.faults.contains(FaultSet::SENSOR_REJECTED)
            || out.diagnostics.faults.contains(FaultSet::SENSOR_SILENT)) as u32;
        largest_correction = largest_correction.max(d.tip_model_error);
        for (qi, r) in q.iter_mut().zip(&rates) {
            *qi += r * DT;
        }
    }
    // The readings were used (the estimate moved off the model by the sag), none refused.
    assert_eq!(rejected_or_silent, 0);
    assert!((largest_correction - sag(n as f64, n as f64).norm()).abs() < 2e-3, "{largest_correction}");
    assert!(d.shape_model_error > 0.0 && d.tip_sensor_age > 0.0 && d.shape_sensor_age.is_finite(), "{d:?}");
    unsafe { wa_controller_free(c) };
}

/// A structurally bad `WaSensors` (unknown size, a flag not 0 or 1, more points than `WA_MAX_SHAPE_POINTS`, a
/// null array with a count) is its documented code with a text, zero rates, and no tick; a bad value (NaN pose or
/// time, a zero quaternion, a reading from the future, a NaN or out-of-range point, disordered points) is the
/// controller's `WA_FAULT_SENSOR_REJECTED` on a tick that runs with finite rates; a non-finite input time is
/// `WA_ERR_INPUT`.
#[test]
fn bad_sensor_input_is_a_code_or_a_fault_and_never_a_nan_rate() {
    // No solver deadline: the claim is about the readings, and a solve cut short on a loaded machine falls back
    // (WA_FALLBACK), which is not what this checks.
    let c = new_c(Some(&WaConfig { solver_time_limit: f64::INFINITY, ..WaConfig::default() })).unwrap();
    let (q, tip) = at_home_with_a_goal(c);
    let mut rates = vec![0.0; q.len()];
    let mut d = WaDiagnostics::default();
    let mut time = 0.0;
    let mut tick_with = |s: &WaSensors, rates: &mut Vec<f64>, d: &mut WaDiagnostics| {
        time += DT;
        rates.fill(7.0);
        let mut s = *s;
        if s.has_tip == 1 && s.tip_time == 0.0 {
            s.tip_time = time;
        }
        tick(c, &q, time, Some(&s), rates, d)
    };
    let good = WaSensors { has_tip: 1, tip, ..WaSensors::default() };
    assert_eq!(tick_with(&good, &mut rates, &mut d), WA_OK);
    assert_eq!(d.faults, 0);

    // Structure: codes, zero rates, a text.
    let points = [WaShapePoint { section: 0, fraction: 0.5, position: tip.position }; 65];
    let structural = [
        (WaSensors { size: 8, ..good }, WA_ERR_SIZE, "WaSensors.size = 8"),
        (WaSensors { has_tip: 2, ..good }, WA_ERR_INVALID, "has_tip = 2"),
        (WaSensors { shape: points.as_ptr(), shape_count: 65, ..good }, WA_ERR_SIZE, "shape_count = 65"),
        (WaSensors { shape: null(), shape_count: 3, ..good }, WA_ERR_NULL, "shape is null with shape_count = 3"),
    ];
    for (s, code, text) in structural {
        assert_eq!(tick_with(&s, &mut rates, &mut d), code, "{text}");
        assert!(rates.iter().all(|&r| r == 0.0), "{text}: {rates:?}");
        assert_eq!((d.status, d.faults), (code, 0), "{text}");
        assert!(last_error(c).contains(text), "{text}: {}", last_error(c));
    }
    // Values: the tick runs, the reading is dropped and reported.
    let nan = f64::NAN;
    let mut nan_pose = good;
    nan_pose.tip.position[1] = nan;
    let mut zero_q = good;
    zero_q.tip.quaternion = [0.0; 4];
    let point = |section: u32, fraction: f64, x: f64| WaShapePoint { section, fraction, position: [x, 0.0, 0.5] };
    let nan_point = [point(0, 0.5, 0.0), point(1, 0.5, nan)];
    let far_section = [point(0, 0.5, 0.0), point(99, 0.5, 0.0)];
    let disordered = [point(1, 0.5, 0.0), point(0, 0.5, 0.0)];
    let shape = |p: &[WaShapePoint]| WaSensors { shape: p.as_ptr(), shape_count: p.len(), ..WaSensors::default() };
    let values = [
        ("NaN position", nan_pose),
        ("zero quaternion", zero_q),
        ("NaN time", WaSensors { tip_time: nan, ..good }),
        ("from the future", WaSensors { tip_time: 10.0, ..good }),
        ("NaN point", WaSensors { shape_time: 0.001, ..shape(&nan_point) }),
        ("section out of range", WaSensors { shape_time: 0.002, ..shape(&far_section) }),
        ("disordered points", WaSensors { shape_time: 0.003, ..shape(&disordered) }),
    ];
    for (what, s) in values {
        let code = tick_with(&s, &mut rates, &mut d);
        assert!(code == WA_OK || code == WA_LIMITS_ACTIVE, "{what}: code {code}: {}", last_error(c));
        assert!(d.faults & WA_FAULT_SENSOR_REJECTED != 0, "{what}: faults {:#b}", d.faults);
        assert!(rates.iter().all(|r| r.is_finite()) && rates.iter().any(|&r| r != 7.0), "{what}: {rates:?}");
    }
    // The input's own time must be finite.
    let code = tick(c, &q, f64::INFINITY, None, &mut rates, &mut d);
    assert_eq!(code, WA_ERR_INPUT, "{}", last_error(c));
    assert!(rates.iter().all(|r| r.is_finite()));
    unsafe { wa_controller_free(c) };
}

/// The sensing settings of `WaConfig` reach the controller, under their C names in errors: a tracker that stops
/// is `WA_FAULT_SENSOR_SILENT` after `sensing_silent_after` and the tasks hold (`sensing_hold`, zero rates), or go
/// on with `sensing_hold_when_silent = 0`; a margin below zero or a policy other than 0 or 1 is refused.
#[test]
fn the_sensing_settings_reach_the_controller() {
    let mut config = WaConfig::default();
    assert_eq!(unsafe { wa_config_default(&mut config) }, WA_OK);
    assert_eq!(config.sensing_margin, ControllerConfig::default().sensing.margin);
    for (bad, field) in [
        (WaConfig { sensing_margin: -1.0, ..config }, "sensing_margin = -1"),
        (WaConfig { sensing_hold_when_silent: 2, ..config }, "sensing_hold_when_silent = 2"),
        (WaConfig { sensing_max_latency: 0.0, ..config }, "sensing_max_latency = 0"),
    ] {
        let (code, text) = new_c(Some(&bad)).unwrap_err();
        assert_eq!(code, WA_ERR_CONFIG, "{text}");
        assert!(text.contains(field), "{field}: {text}");
    }
    let mut speed = [0.0; 2];
    for hold in [1, 0] {
        let config = WaConfig { sensing_silent_after: 0.02, sensing_hold_when_silent: hold, ..config };
        let c = new_c(Some(&config)).unwrap();
        let (q, tip) = at_home_with_a_goal(c);
        let (mut rates, mut d) = (vec![0.0; q.len()], WaDiagnostics::default());
        // One reading at t = 0, then nothing new: silent once 20 ms have passed.
        let s = WaSensors { has_tip: 1, tip, tip_time: 0.0, ..WaSensors::default() };
        let mut first_silent = None;
        for k in 0..20 {
            let t = k as f64 * DT;
            assert!(tick(c, &q, t, Some(&s), &mut rates, &mut d) >= 0, "{}", last_error(c));
            if d.faults & WA_FAULT_SENSOR_SILENT != 0 && first_silent.is_none() {
                first_silent = Some(t);
            }
        }
        let first = first_silent.expect("the tracker went silent");
        assert!(first > 0.02 - 1e-9 && first <= 0.022 + 1e-9, "silent at {first} s");
        assert_eq!(d.sensing_hold, hold, "hold policy {hold}");
        speed[hold as usize] = rates.iter().map(|r| r.abs()).fold(0.0, f64::max);
        unsafe { wa_controller_free(c) };
    }
    // Holding asks for no motion; going on with the model's offset still moves toward the goal.
    assert!(speed[0] > 0.0 && speed[1] < 1e-6 * speed[0], "largest rate: model {}, hold {}", speed[0], speed[1]);
}

/// `wa_set_obstacle_contact`: an obstacle pressed on with a bound reports the model's contact force (up to the
/// bound: it binds) and leaves `min_clearance`; 0 makes it untouchable again (no force; its clearance is reported); an index
/// past the list and a negative or non-finite number are codes.
#[test]
fn an_obstacle_may_be_touched_up_to_a_force() {
    let c = new_c(None).unwrap();
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    assert_eq!(unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) }, WA_OK);
    let mut tip = WaPose::default();
    assert_eq!(unsafe { wa_tip_pose(c, q.as_ptr(), m, &mut tip) }, WA_OK);
    // A wall 6 cm beside the tip's axis, and the tip asked to go through it.
    let mut wall = WaObstacle { kind: WA_BOX, dims: [0.05, 0.3, 0.3], pose: tip, ..WaObstacle::default() };
    wall.pose.position[0] += 0.11;
    wall.pose.quaternion = [0.0, 0.0, 0.0, 1.0];
    assert_eq!(unsafe { wa_set_obstacles(c, &wall, 1) }, WA_OK);
    let goal = [tip.position[0] + 0.12, tip.position[1], tip.position[2]];
    assert_eq!(unsafe { wa_set_tip_position(c, goal.as_ptr()) }, WA_OK);

    assert_eq!(unsafe { wa_set_obstacle_contact(c, 1, 5.0, 0.0) }, WA_ERR_SIZE);
    for (f, k) in [(-1.0, 0.0), (f64::NAN, 0.0), (5.0, -2.0), (f64::INFINITY, 0.0)] {
        assert_eq!(unsafe { wa_set_obstacle_contact(c, 0, f, k) }, WA_ERR_INVALID, "{f} {k}");
    }
    assert_eq!(unsafe { wa_set_obstacle_contact(c, 0, 5.0, 2000.0) }, WA_OK);
    let (mut rates, mut d) = (vec![0.0; m], WaDiagnostics::default());
    let mut largest: f64 = 0.0;
    for k in 0..400 {
        assert!(tick(c, &q, k as f64 * DT, None, &mut rates, &mut d) >= 0, "{}", last_error(c));
        assert!(d.min_clearance.is_infinite(), "a touchable obstacle is not a clearance: {d:?}");
        largest = largest.max(d.contact_force);
        for (qi, r) in q.iter_mut().zip(&rates) {
            *qi += r * DT;
        }
    }
    // The row is linearised over a tick: the bound holds to a small fraction of it.
    assert!(largest > 4.5 && largest <= 5.0 * (1.0 + 1e-3), "contact force {largest} N of a 5 N bound");
    assert_eq!(unsafe { wa_set_obstacle_contact(c, 0, 0.0, 0.0) }, WA_OK);
    assert!(tick(c, &q, 1.0, None, &mut rates, &mut d) >= 0);
    assert_eq!(d.contact_force, 0.0);
    assert!(d.min_clearance.is_finite(), "untouchable again: {d:?}");
    unsafe { wa_controller_free(c) };
}
