//! The C ABI's contract, called from Rust exactly as C would call it: every bad pointer, size, number and file is
//! an error code with a text, a caught panic is a code (and poisons the handle), and whatever comes in, the rates
//! that come out are finite, within the rate limits, and keep the travel.

use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

use proptest::prelude::*;
use wholearm::control::guarantee;
use wholearm::ffi::*;
use wholearm::robot::{ActuatorLimits, Range};

const OCTARM: &str = "scenarios/robots/octarm.toml";
const DT: f64 = 0.002;

fn new(path: &str) -> *mut WaController {
    let path = CString::new(path).unwrap();
    let mut c = null_mut();
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), null(), &mut c) }, WA_OK);
    assert!(!c.is_null());
    c
}

fn last_error(c: *const WaController) -> String {
    let mut buf = [0 as c_char; 512];
    unsafe { wa_last_error(c, buf.as_mut_ptr(), buf.len()) };
    unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned()
}

/// The limits as the C ABI reports them.
fn limits(c: *const WaController) -> ActuatorLimits {
    let m = unsafe { wa_actuator_count(c) } as usize;
    let (mut min, mut max, mut rate) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let code = unsafe { wa_actuator_limits(c, min.as_mut_ptr(), max.as_mut_ptr(), rate.as_mut_ptr(), m) };
    assert_eq!(code, WA_OK);
    ActuatorLimits { travel: min.iter().zip(&max).map(|(&min, &max)| Range { min, max }).collect(), max_rate: rate }
}

fn home(c: *const WaController) -> Vec<f64> {
    let m = unsafe { wa_actuator_count(c) } as usize;
    let mut q = vec![0.0; m];
    assert_eq!(unsafe { wa_home_actuators(c, q.as_mut_ptr(), m) }, WA_OK);
    q
}

fn tick(c: *mut WaController, q: &[f64], dt: f64, elapsed: f64, rates: &mut [f64], d: &mut WaDiagnostics) -> i32 {
    unsafe { wa_tick(c, q.as_ptr(), q.len(), 0.0, dt, elapsed, null(), rates.as_mut_ptr(), rates.len(), d) }
}

/// The guarantee of every tick ([`guarantee::check`]), over the period the controller plans a hold for (dt, at most
/// the default `monitor.max_period` of 1 s).
fn assert_safe(l: &ActuatorLimits, q: &[f64], rates: &[f64], dt: f64) {
    if let Err(breach) = guarantee::check(l, q, rates, dt.min(1.0)) {
        panic!("{breach}: rates {rates:?} at {q:?}");
    }
}

#[test]
fn creation_errors_are_codes_with_text() {
    let mut c = null_mut();
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, null(), null(), &mut c) }, WA_ERR_NULL);
    let path = CString::new(OCTARM).unwrap();
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), null(), null_mut()) }, WA_ERR_NULL);
    let missing = CString::new("no/such/robot.toml").unwrap();
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, missing.as_ptr(), null(), &mut c) }, WA_ERR_ROBOT);
    assert!(c.is_null());
    assert!(last_error(null()).contains("no/such/robot.toml"), "{}", last_error(null()));

    let text = std::fs::read_to_string(OCTARM).unwrap().replace("max_curvature = 6.0", "max_curvature = -6.0");
    let text = CString::new(text).unwrap();
    assert_eq!(unsafe { wa_controller_new_from_toml(WA_ABI_VERSION, text.as_ptr(), null(), &mut c) }, WA_ERR_ROBOT);
    let e = last_error(null());
    assert!(e.contains("max_curvature") && e.contains("-6"), "{e}");

    let mut config = WaConfig { size: size_of::<WaConfig>() as u32, ..unsafe { std::mem::zeroed::<WaConfig>() } };
    assert_eq!(unsafe { wa_config_default(null_mut()) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_config_default(&mut config) }, WA_OK);
    assert_eq!(config.size as usize, size_of::<WaConfig>());
    assert!(config.safe_distance > 0.0 && config.max_period > 0.0, "{config:?}");
    for bad in [f64::NAN, -0.01, 10.0] {
        let mut cfg = config;
        cfg.safe_distance = bad;
        assert_eq!(
            unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), &cfg, &mut c) },
            WA_ERR_CONFIG,
            "safe_distance {bad}"
        );
        assert!(last_error(null()).contains("safe_distance"), "{}", last_error(null()));
    }
    let mut cfg = config;
    cfg.max_period = 0.0;
    assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), &cfg, &mut c) }, WA_ERR_CONFIG);
    assert!(last_error(null()).contains("max_period"));

    // Invalid UTF-8 in the path.
    let bytes = [0xff_u8, 0xfe, 0];
    assert_eq!(
        unsafe { wa_controller_new(WA_ABI_VERSION, bytes.as_ptr() as *const c_char, null(), &mut c) },
        WA_ERR_INVALID
    );
    unsafe { wa_controller_free(null_mut()) };
}

#[test]
fn bad_pointers_sizes_and_numbers_at_the_tick_are_codes() {
    let c = new(OCTARM);
    let l = limits(c);
    let q = home(c);
    let m = q.len();
    let mut rates = vec![7.0; m];
    let mut d = WaDiagnostics::default();

    assert_eq!(
        unsafe { wa_tick(null_mut(), q.as_ptr(), m, 0.0, DT, 0.0, null(), rates.as_mut_ptr(), m, &mut d) },
        WA_ERR_NULL
    );
    assert_eq!(unsafe { wa_tick(c, null(), m, 0.0, DT, 0.0, null(), rates.as_mut_ptr(), m, &mut d) }, WA_ERR_NULL);
    assert!(rates.iter().all(|&r| r == 0.0), "rates zeroed on error");
    assert!(last_error(c).contains("null"), "{}", last_error(c));
    assert_eq!(unsafe { wa_tick(c, q.as_ptr(), m, 0.0, DT, 0.0, null(), null_mut(), m, &mut d) }, WA_ERR_NULL);
    let mut short = vec![7.0; m - 1];
    assert_eq!(
        unsafe { wa_tick(c, q.as_ptr(), m, 0.0, DT, 0.0, null(), short.as_mut_ptr(), m - 1, &mut d) },
        WA_ERR_SIZE
    );
    assert!(short.iter().all(|&r| r == 7.0), "a short buffer is not written");
    assert_eq!(
        unsafe { wa_tick(c, q.as_ptr(), m - 1, 0.0, DT, 0.0, null(), rates.as_mut_ptr(), m, &mut d) },
        WA_ERR_SIZE
    );
    assert!(last_error(c).contains(&format!("{} given", m - 1)), "{}", last_error(c));
    // A longer buffer is fine: only the first m are written.
    let mut long = vec![7.0; m + 3];
    assert!(unsafe { wa_tick(c, q.as_ptr(), m, 0.0, DT, 0.0, null(), long.as_mut_ptr(), m + 3, null_mut()) } >= 0);
    assert!(long[m..].iter().all(|&r| r == 7.0));

    // Non-finite measurements, bad periods and a bad elapsed time: rejected, the hold command sent.
    for (i, v) in [(0, f64::NAN), (4, f64::INFINITY), (8, f64::NEG_INFINITY)] {
        let mut bad = q.clone();
        bad[i] = v;
        assert_eq!(tick(c, &bad, DT, DT, &mut rates, &mut d), WA_ERR_INPUT);
        assert_eq!(d.status, WA_ERR_INPUT);
        assert!(rates.iter().all(|&r| r == 0.0));
        assert!(last_error(c).contains("NonFiniteMeasurement"), "{}", last_error(c));
    }
    for (dt, elapsed) in
        [(0.0, DT), (-DT, DT), (f64::NAN, DT), (f64::INFINITY, DT), (1e9, DT), (DT, -1.0), (DT, f64::NAN)]
    {
        assert_eq!(tick(c, &q, dt, elapsed, &mut rates, &mut d), WA_ERR_INPUT, "dt {dt}, elapsed {elapsed}");
        assert!(last_error(c).contains("BadPeriod"), "{}", last_error(c));
        assert_safe(&l, &q, &rates, DT);
    }
    // Values outside their travel: accepted, reported, and the rates move them back.
    let mut outside = q.clone();
    let (t1, t5) = (l.travel[1], l.travel[5]);
    outside[1] = t1.max + 0.05 * (t1.max - t1.min);
    outside[5] = t5.min - 0.05 * (t5.max - t5.min);
    let code = tick(c, &outside, DT, DT, &mut rates, &mut d);
    assert!(code >= 0 || code == WA_ERR_INPUT, "code {code}");
    assert!(d.faults & WA_FAULT_OUTSIDE_TRAVEL != 0);
    assert!(rates[1] < 0.0 && rates[5] > 0.0, "{rates:?}");
    assert_safe(&l, &outside, &rates, DT);
    unsafe { wa_controller_free(c) };
}

#[test]
fn bad_commands_and_obstacles_are_codes() {
    let c = new(OCTARM);
    let nan3 = [f64::NAN, 0.0, 0.0];
    let ok3 = [0.0, 0.0, 0.9];
    assert_eq!(unsafe { wa_set_tip_position(c, nan3.as_ptr()) }, WA_ERR_INVALID);
    assert_eq!(unsafe { wa_set_tip_position(c, null()) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_set_tip_position(null_mut(), ok3.as_ptr()) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_set_tip_twist(c, ok3.as_ptr(), nan3.as_ptr()) }, WA_ERR_INVALID);
    let zero_q = WaPose { position: [0.0, 0.0, 0.9], quaternion: [0.0; 4] };
    assert_eq!(unsafe { wa_set_tip_pose(c, &zero_q) }, WA_ERR_INVALID);
    let inf = WaPose { position: [f64::INFINITY, 0.0, 0.9], quaternion: [0.0, 0.0, 0.0, 1.0] };
    assert_eq!(unsafe { wa_set_tip_pose(c, &inf) }, WA_ERR_INVALID);
    assert_eq!(unsafe { wa_set_shape_target(c, 3, 0.3, 1.0, 0.0) }, WA_ERR_SIZE);
    assert_eq!(unsafe { wa_set_shape_target(c, 0, 0.3, f64::NAN, 0.0) }, WA_ERR_INVALID);
    assert_eq!(unsafe { wa_set_shape_target(c, 0, f64::INFINITY, 1.0, 0.0) }, WA_ERR_INVALID);
    assert_eq!(unsafe { wa_set_shape_target(c, 0, f64::NAN, 2.0, 0.5) }, WA_OK);

    let ball = |radius| WaObstacle {
        kind: WA_SPHERE,
        dims: [radius, 0.0, 0.0],
        pose: WaPose { position: [0.3, 0.0, 0.5], quaternion: [0.0, 0.0, 0.0, 1.0] },
        ..WaObstacle::default()
    };
    assert_eq!(unsafe { wa_set_obstacles(c, null(), 2) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_set_obstacles(c, null(), 0) }, WA_OK);
    let bad = [ball(0.05), ball(-0.05)];
    assert_eq!(unsafe { wa_set_obstacles(c, bad.as_ptr(), 2) }, WA_ERR_INVALID);
    assert!(last_error(c).contains("obstacle 1") && last_error(c).contains("radius"), "{}", last_error(c));
    let unknown = [WaObstacle { kind: 99, ..ball(0.05) }];
    assert_eq!(unsafe { wa_set_obstacles(c, unknown.as_ptr(), 1) }, WA_ERR_INVALID);
    assert!(last_error(c).contains("unknown kind 99"), "{}", last_error(c));
    let good = [ball(0.05)];
    assert_eq!(unsafe { wa_set_obstacles(c, good.as_ptr(), 1) }, WA_OK);
    let pose = good[0].pose;
    assert_eq!(unsafe { wa_set_obstacle_pose(c, 1, &pose, null()) }, WA_ERR_SIZE);
    assert_eq!(unsafe { wa_set_obstacle_pose(c, 0, &pose, nan3.as_ptr()) }, WA_ERR_INVALID);
    let v = [0.0, 0.0, -0.1];
    assert_eq!(unsafe { wa_set_obstacle_pose(c, 0, &pose, v.as_ptr()) }, WA_OK);

    // A cut error text keeps its NUL and reports the full length.
    let mut tiny = [1 as c_char; 8];
    assert_eq!(unsafe { wa_set_obstacles(c, unknown.as_ptr(), 1) }, WA_ERR_INVALID);
    let full = unsafe { wa_last_error(c, tiny.as_mut_ptr(), tiny.len()) };
    assert!(full as usize > tiny.len());
    assert_eq!(tiny[7], 0);
    assert_eq!(unsafe { CStr::from_ptr(tiny.as_ptr()) }.to_bytes().len(), 7);

    let q = home(c);
    let mut short = vec![0.0; q.len() - 1];
    assert_eq!(unsafe { wa_home_actuators(c, short.as_mut_ptr(), short.len()) }, WA_ERR_SIZE);
    let mut tip = WaPose::default();
    assert_eq!(unsafe { wa_tip_pose(c, q.as_ptr(), q.len() - 1, &mut tip) }, WA_ERR_SIZE);
    assert_eq!(unsafe { wa_tip_pose(c, q.as_ptr(), q.len(), &mut tip) }, WA_OK);
    assert!(tip.position[2] > 0.5, "{:?}", tip.position);
    assert_eq!(unsafe { wa_clear_command(c) }, WA_OK);
    assert_eq!(unsafe { wa_reset_faults(c) }, WA_OK);
    assert!(!wa_version().is_null());
    unsafe { wa_controller_free(c) };
}

#[test]
fn a_panic_inside_a_tick_is_a_code_and_poisons_the_handle() {
    let c = new(OCTARM);
    let q = home(c);
    let mut rates = vec![7.0; q.len()];
    let mut d = WaDiagnostics::default();
    unsafe { inject_panic(c) };
    assert_eq!(tick(c, &q, DT, DT, &mut rates, &mut d), WA_ERR_PANIC);
    assert!(rates.iter().all(|&r| r == 0.0));
    assert!(last_error(c).contains("poisoned"), "{}", last_error(c));
    // Every later tick refuses, with zero rates.
    rates.fill(7.0);
    assert_eq!(tick(c, &q, DT, DT, &mut rates, &mut d), WA_ERR_PANIC);
    assert!(rates.iter().all(|&r| r == 0.0));
    unsafe { wa_controller_free(c) };
}

#[test]
fn an_unreachable_command_and_a_jittering_period_stay_safe() {
    for robot in ["scenarios/robots/air-octor.toml", OCTARM] {
        let c = new(robot);
        let l = limits(c);
        let mut q = home(c);
        let mut rates = vec![0.0; q.len()];
        let mut d = WaDiagnostics::default();
        let far = [5.0, -3.0, -2.0];
        assert_eq!(unsafe { wa_set_tip_position(c, far.as_ptr()) }, WA_OK);
        let mut rng = 0x2545_f491_4f6c_dd1d_u64;
        let mut unit = move || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut late = 0;
        for k in 0..3000 {
            // dt between 0.5 and 2 periods; sometimes the loop is late by up to 4 periods.
            let dt = DT * (0.5 + 1.5 * unit());
            let elapsed = if k > 0 && unit() < 0.05 { DT * (1.0 + 4.0 * unit()) } else { DT };
            let code = tick(c, &q, dt, elapsed, &mut rates, &mut d);
            assert!(code >= 0, "tick {k}: code {code}: {}", last_error(c));
            late += usize::from(d.faults & WA_FAULT_LATE_TICK != 0);
            assert_safe(&l, &q, &rates, dt);
            for (qi, r) in q.iter_mut().zip(&rates) {
                *qi += r * dt;
            }
        }
        assert!(late > 50, "late ticks were reported: {late}");
        unsafe { wa_controller_free(c) };
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Arbitrary measured values (finite, non-finite, far outside travel), periods and commands: never a panic,
    /// never a non-finite or unsafe rate.
    #[test]
    fn arbitrary_tick_inputs_give_safe_rates(
        raw in proptest::collection::vec(prop_oneof![
            8 => -1.0..2.0_f64,
            1 => -1e7..1e7_f64,
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
        ], 9),
        spread in 0.0..1.0_f64,
        dt in prop_oneof![4 => 1e-4..0.05_f64, 1 => -1.0..1e3_f64],
        elapsed in prop_oneof![4 => 0.0..0.05_f64, 1 => -1.0..1e3_f64],
        target in proptest::array::uniform3(-3.0..3.0_f64),
    ) {
        let c = new(OCTARM);
        let l = limits(c);
        // Mostly near the travel (spread 0: inside), sometimes far from it; pressures are scaled from [-1, 2].
        let q: Vec<f64> = raw
            .iter()
            .enumerate()
            .map(|(i, &u)| if u.abs() <= 2.0 { l.travel[i].min + (u * spread + 0.5 * (1.0 - spread)) * (l.travel[i].max - l.travel[i].min) } else { u })
            .collect();
        unsafe { wa_set_tip_position(c, target.as_ptr()) };
        let mut rates = vec![f64::NAN; q.len()];
        let mut d = WaDiagnostics::default();
        for _ in 0..3 {
            let code = tick(c, &q, dt, elapsed, &mut rates, &mut d);
            prop_assert!([WA_OK, WA_LIMITS_ACTIVE, WA_FALLBACK, WA_ERR_INPUT].contains(&code), "code {code}");
            if q.iter().all(|v| v.is_finite()) {
                assert_safe(&l, &q, &rates, if dt.is_finite() && dt > 0.0 { dt } else { 1.0 });
            } else {
                prop_assert!(rates.iter().all(|&r| r == 0.0));
            }
        }
        unsafe { wa_controller_free(c) };
    }
}

/// A caller built against another ABI version is refused at creation, with a text naming both versions; the
/// library reports its own version.
#[test]
fn another_abi_version_is_refused_at_creation() {
    assert_eq!(wa_abi_version(), WA_ABI_VERSION);
    let path = CString::new(OCTARM).unwrap();
    let text = CString::new(std::fs::read_to_string(OCTARM).unwrap()).unwrap();
    for version in [0, WA_ABI_VERSION + 1, u32::MAX] {
        let mut c = null_mut();
        assert_eq!(unsafe { wa_controller_new(version, path.as_ptr(), null(), &mut c) }, WA_ERR_VERSION);
        assert!(c.is_null());
        let e = last_error(null());
        assert!(
            e.contains(&format!("WA_ABI_VERSION {version}")) && e.contains(&format!("implements {WA_ABI_VERSION}")),
            "{e}"
        );
        assert_eq!(unsafe { wa_controller_new_from_toml(version, text.as_ptr(), null(), &mut c) }, WA_ERR_VERSION);
        assert!(c.is_null());
    }
}

/// A struct whose `size` is not one this library knows (zero: not set; larger: a newer header; smaller: not a
/// layout it ever had) is refused with `WA_ERR_SIZE` and a text naming the struct and the size, at creation, in
/// `wa_config_default`, in `wa_set_obstacles` and in `wa_tick` (rates zeroed, diagnostics not written).
#[test]
fn unknown_struct_sizes_are_refused() {
    let path = CString::new(OCTARM).unwrap();
    let full = size_of::<WaConfig>() as u32;
    for size in [0, 4, full - 8, full + 8] {
        let mut config = WaConfig { size, ..WaConfig::default() };
        let mut c = null_mut();
        assert_eq!(unsafe { wa_controller_new(WA_ABI_VERSION, path.as_ptr(), &config, &mut c) }, WA_ERR_SIZE);
        assert!(c.is_null());
        let e = last_error(null());
        assert!(e.contains(&format!("WaConfig.size = {size}")) && e.contains(&full.to_string()), "{e}");
        config.safe_distance = -1.0;
        assert_eq!(unsafe { wa_config_default(&mut config) }, WA_ERR_SIZE);
        assert_eq!(config.safe_distance, -1.0, "a config of unknown size is not written");
        assert!(last_error(null()).contains(&format!("WaConfig.size = {size}")));
    }

    let c = new(OCTARM);
    let ball = WaObstacle {
        kind: WA_SPHERE,
        dims: [0.05, 0.0, 0.0],
        pose: WaPose { position: [0.3, 0.0, 0.5], quaternion: [0.0, 0.0, 0.0, 1.0] },
        ..WaObstacle::default()
    };
    let wrong = [WaObstacle { size: 8, ..ball }];
    assert_eq!(unsafe { wa_set_obstacles(c, wrong.as_ptr(), 1) }, WA_ERR_SIZE);
    assert!(last_error(c).contains("obstacle 0: WaObstacle.size = 8"), "{}", last_error(c));
    let mixed = [ball, WaObstacle { size: 0, ..ball }];
    assert_eq!(unsafe { wa_set_obstacles(c, mixed.as_ptr(), 2) }, WA_ERR_SIZE);
    assert!(last_error(c).contains("obstacle 1"), "{}", last_error(c));
    assert_eq!(unsafe { wa_set_obstacles(c, [ball, ball].as_ptr(), 2) }, WA_OK);

    let q = home(c);
    let mut rates = vec![7.0; q.len()];
    let mut d = WaDiagnostics { size: 12, status: 99, ..WaDiagnostics::default() };
    assert_eq!(tick(c, &q, DT, DT, &mut rates, &mut d), WA_ERR_SIZE);
    assert!(rates.iter().all(|&r| r == 0.0));
    assert_eq!((d.size, d.status), (12, 99), "diagnostics of unknown size are not written");
    assert!(last_error(c).contains("diagnostics: WaDiagnostics.size = 12"), "{}", last_error(c));
    let mut d = WaDiagnostics { status: 99, ..WaDiagnostics::default() };
    assert!(tick(c, &q, DT, DT, &mut rates, &mut d) >= 0);
    assert_eq!(d.size as usize, size_of::<WaDiagnostics>(), "the caller's size is kept");
    assert!(d.status >= 0 && d.planning_period == DT, "{d:?}");
    unsafe { wa_controller_free(c) };
}

/// `WaDiagnostics` carries every field of the controller's published telemetry (`control::telemetry::FIELDS`),
/// under the table's name and with its value, and nothing else but `size` and `status`: a field added to the table
/// and not to the C struct, or carried under another name or from another quantity, fails here.
#[test]
fn the_c_diagnostics_carry_every_telemetry_field() {
    use wholearm::control::telemetry::{FIELDS, Telemetry};
    // A different, non-zero value in every published quantity.
    let g = wholearm::control::telemetry::distinct_diagnostics();
    let d = diagnostics(WA_LIMITS_ACTIVE, &g);
    // The struct's fields as its derived Debug lists them: `WaDiagnostics { size: 160, status: 1, ... }`.
    let text = format!("{d:?}");
    let body = text.strip_prefix("WaDiagnostics { ").and_then(|t| t.strip_suffix(" }")).expect(&text);
    let carried: Vec<(&str, f64)> = body
        .split(", ")
        .map(|kv| {
            let (k, v) = kv.split_once(": ").expect(kv);
            (k, v.parse().expect(kv))
        })
        .collect();
    assert_eq!(&carried[..2], &[("size", size_of::<WaDiagnostics>() as f64), ("status", f64::from(WA_LIMITS_ACTIVE))]);
    let values = Telemetry::of(&g).values();
    for (f, v) in FIELDS.iter().zip(values) {
        assert_ne!(v.as_f64(), 0.0, "{}: the test should set it", f.name);
        let found = carried.iter().find(|(k, _)| *k == f.name);
        assert_eq!(found, Some(&(f.name, v.as_f64())), "WaDiagnostics.{}", f.name);
    }
    assert_eq!(carried.len(), 2 + FIELDS.len(), "WaDiagnostics has fields the telemetry table does not: {carried:?}");
}

/// The C ABI's depth-sensor path: two clouds, one given to the controller; a frame filled into the other and
/// swapped in changes what the tick sees (a point in the arm's way becomes a near pair), and the caller's handle
/// then holds the old frame; the same from a voxel grid; a frame over the capacity, a null buffer, an unknown
/// index and a ninth cloud are refused with their codes and texts; `wa_set_obstacles` keeps the clouds.
#[test]
fn clouds_are_filled_by_the_caller_and_swapped_in() {
    let c = new("scenarios/robots/octarm.toml");
    let q = home(c);
    let m = q.len();
    let mut tip = WaPose::default();
    assert_eq!(unsafe { wa_tip_pose(c, q.as_ptr(), m, &mut tip) }, WA_OK);
    let name = CString::new("depth").unwrap();
    let (mut held, mut frame) = (null_mut(), null_mut());
    for h in [&mut held, &mut frame] {
        assert_eq!(unsafe { wa_cloud_new(name.as_ptr(), 100, 0.0, 0.0, 0, 0.0, h) }, WA_OK);
    }
    let mut index = 99;
    assert_eq!(unsafe { wa_add_cloud(c, &mut held, &mut index) }, WA_OK);
    assert!(held.is_null() && index == 0);
    let (mut rates, mut d) = (vec![0.0; m], WaDiagnostics::default());
    assert_eq!(tick(c, &q, 0.002, 0.002, &mut rates, &mut d), WA_OK);
    assert_eq!(d.near_pairs, 0);
    let p = tip.position;
    let xyz = [p[0] + 0.09, p[1], p[2] - 0.02, f64::NAN, 0.0, 0.0];
    assert_eq!(unsafe { wa_cloud_set_points(frame, xyz.as_ptr(), 2) }, WA_OK);
    assert_eq!((unsafe { wa_cloud_len(frame) }, unsafe { wa_cloud_skipped(frame) }), (1, 1));
    assert_eq!(unsafe { wa_swap_cloud(c, 0, frame) }, WA_OK);
    assert_eq!(unsafe { wa_cloud_len(frame) }, 0, "the caller holds the old, empty frame");
    assert_eq!(tick(c, &q, 0.002, 0.002, &mut rates, &mut d), WA_OK);
    assert!(d.near_pairs > 0, "the swapped-in point is not seen");
    // A voxel grid beside the tip.
    let occupied = [1u8; 27];
    let (origin, dims) = ([p[0] + 0.08, p[1] - 0.015, p[2] - 0.05], [3usize, 3, 3]);
    assert_eq!(unsafe { wa_cloud_set_voxels(frame, origin.as_ptr(), 0.01, dims.as_ptr(), occupied.as_ptr()) }, WA_OK);
    assert_eq!(unsafe { wa_cloud_len(frame) }, 26, "the centre voxel is inside");
    assert_eq!(unsafe { wa_swap_cloud(c, 0, frame) }, WA_OK);
    assert_eq!(tick(c, &q, 0.002, 0.002, &mut rates, &mut d), WA_OK);
    assert!(d.near_pairs > 0);
    // Refusals.
    let big = vec![0.5; 3 * 101];
    assert_eq!(unsafe { wa_cloud_set_points(frame, big.as_ptr(), 101) }, WA_ERR_SIZE);
    let mut buf = [0 as c_char; 256];
    unsafe { wa_cloud_last_error(frame, buf.as_mut_ptr(), buf.len()) };
    let text = unsafe { CStr::from_ptr(buf.as_ptr()) }.to_str().unwrap().to_string();
    assert_eq!(text, "point cloud \"depth\": a frame of 101 points exceeds the cloud's capacity of 100");
    assert_eq!(unsafe { wa_cloud_len(frame) }, 1, "the last frame stays");
    assert_eq!(unsafe { wa_cloud_set_points(frame, null(), 3) }, WA_ERR_NULL);
    assert_eq!(unsafe { wa_swap_cloud(c, 3, frame) }, WA_ERR_SIZE);
    let mut bad = null_mut();
    assert_eq!(unsafe { wa_cloud_new(name.as_ptr(), 0, 0.0, 0.0, 0, 0.0, &mut bad) }, WA_ERR_INVALID);
    assert!(last_error(null()).contains("capacity = 0"), "{}", last_error(null()));
    for k in 1..=8 {
        let mut more = null_mut();
        assert_eq!(unsafe { wa_cloud_new(name.as_ptr(), 1, 0.0, 0.0, 0, 0.0, &mut more) }, WA_OK);
        let code = unsafe { wa_add_cloud(c, &mut more, &mut index) };
        assert_eq!(code, if k < 8 { WA_OK } else { WA_ERR_SIZE }, "cloud {k}");
        unsafe { wa_cloud_free(more) };
    }
    assert!(last_error(c).contains("at most WA_MAX_CLOUDS = 8"), "{}", last_error(c));
    // Replacing the shape obstacles keeps the clouds.
    assert_eq!(unsafe { wa_set_obstacles(c, null(), 0) }, WA_OK);
    assert_eq!(tick(c, &q, 0.002, 0.002, &mut rates, &mut d), WA_OK);
    assert!(d.near_pairs > 0, "wa_set_obstacles dropped the clouds");
    unsafe { wa_cloud_free(frame) };
    unsafe { wa_controller_free(c) };
}
