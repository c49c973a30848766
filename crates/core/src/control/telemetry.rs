//! The controller's published per-tick telemetry: one table of scalar fields (name, type, unit, doc, and how each
//! is read from [`Diagnostics`]), so that every carrier of it — the C ABI's `WaDiagnostics`, the log's
//! `ControllerState` channel, `review` — is driven from one definition.
//!
//! Why a table and a struct: the carriers must stay plain structs (a `repr(C)` struct for C, a protobuf-derived
//! one for the log), so the table cannot generate them. Instead [`Telemetry`] is generated from the table, and each
//! carrier fills itself by destructuring a [`Telemetry`] *exhaustively* (no `..`): a field added here is a compile
//! error in every conversion until it is carried (or explicitly dropped there with `name: _`). [`FIELDS`] gives
//! the names, units and docs at run time: readers of logs use [`Field::log_name`] instead of string literals, and
//! the tests of the carriers check every entry against the C struct and the log's schema.
//!
//! Not published (and so not here): `row_capacity` and `proximity_queries`, internal sizes of the solver and the
//! collision stage. The fault set is published as bits; its names are [`super::FaultSet::ALL`].

use super::Diagnostics;

/// The type of a field's value as the controller reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A 64-bit float.
    F64,
    /// A 32-bit unsigned integer (a count or a bit set).
    U32,
    /// A flag.
    Bool,
}

/// A field's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A float.
    F64(f64),
    /// An unsigned integer.
    U32(u32),
    /// A flag.
    Bool(bool),
}

impl Value {
    /// The value as f64 (a flag is 0 or 1).
    pub fn as_f64(self) -> f64 {
        match self {
            Value::F64(v) => v,
            Value::U32(v) => f64::from(v),
            Value::Bool(b) => f64::from(u8::from(b)),
        }
    }

    /// Its kind.
    pub fn kind(self) -> Kind {
        match self {
            Value::F64(_) => Kind::F64,
            Value::U32(_) => Kind::U32,
            Value::Bool(_) => Kind::Bool,
        }
    }
}

/// One entry of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Field {
    /// The field's name: in [`Telemetry`] and in the C ABI's `WaDiagnostics`.
    pub name: &'static str,
    /// Its type.
    pub kind: Kind,
    /// Its unit ("" for counts, bit sets, flags and dimensionless values).
    pub unit: &'static str,
    /// What it is.
    pub doc: &'static str,
    /// Its name in the log's `ControllerState` messages (the same as `name` unless the log rescales it).
    pub log_name: &'static str,
    /// Its unit in the log.
    pub log_unit: &'static str,
    /// The factor from `unit` to `log_unit` (1 unless the log rescales it).
    pub log_scale: f64,
}

/// The first argument if there is one, else the second (optional parts of a table entry).
macro_rules! given_or {
    (, $default:expr) => {
        $default
    };
    ($given:expr, $default:expr) => {
        $given
    };
}

/// Generates [`Telemetry`], [`Telemetry::of`], [`Telemetry::values`], one [`Field`] constant per entry and
/// [`FIELDS`] from one list.
macro_rules! table {
    ($(
        #[doc = $doc:literal]
        $konst:ident $name:ident : $ty:ident [$unit:literal]
        $(log $log:ident [$log_unit:literal] * $scale:literal)?
        = |$d:ident| $get:expr;
    )*) => {
        /// One tick's published telemetry, as [`FIELDS`] describes it (units: see each field).
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct Telemetry {
            $(
                #[doc = $doc]
                pub $name: $ty,
            )*
        }

        impl Telemetry {
            /// Reads the published telemetry from a tick's diagnostics.
            pub fn of(diagnostics: &Diagnostics) -> Telemetry {
                Telemetry { $( $name: { let $d = diagnostics; $get }, )* }
            }

            /// Every field's value, in the order of [`FIELDS`].
            pub fn values(&self) -> [Value; FIELDS.len()] {
                [$( Value::from(self.$name), )*]
            }
        }

        $(
            #[doc = concat!("The table entry of `", stringify!($name), "`: ", $doc)]
            pub const $konst: Field = Field {
                name: stringify!($name),
                kind: <$ty as KindOf>::KIND,
                unit: $unit,
                doc: $doc,
                log_name: given_or!($(stringify!($log))?, stringify!($name)),
                log_unit: given_or!($($log_unit)?, $unit),
                log_scale: given_or!($($scale)?, 1.0),
            };
        )*

        /// The whole table, in the order of [`Telemetry`]'s fields.
        pub const FIELDS: &[Field] = &[$($konst),*];
    };
}

/// The [`Kind`] of a Rust field type.
trait KindOf {
    const KIND: Kind;
}
impl KindOf for f64 {
    const KIND: Kind = Kind::F64;
}
impl KindOf for u32 {
    const KIND: Kind = Kind::U32;
}
impl KindOf for bool {
    const KIND: Kind = Kind::Bool;
}

impl From<f64> for Value {
    fn from(v: f64) -> Value {
        Value::F64(v)
    }
}
impl From<u32> for Value {
    fn from(v: u32) -> Value {
        Value::U32(v)
    }
}
impl From<bool> for Value {
    fn from(v: bool) -> Value {
        Value::Bool(v)
    }
}

/// 0 for a value that is not finite (an "absent" ∞), else the value.
fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

table! {
    /// Tip position error, m.
    POSITION_ERROR position_error: f64 ["m"] = |d| d.errors.position;
    /// Tip orientation error, rad.
    ORIENTATION_ERROR orientation_error: f64 ["rad"] = |d| d.errors.orientation;
    /// Largest backbone-point target error, m.
    POINT_ERROR point_error: f64 ["m"] = |d| d.errors.point;
    /// Largest shape-target curvature error, 1/m.
    CURVATURE_ERROR curvature_error: f64 ["1/m"] = |d| d.errors.curvature;
    /// Smallest singular value of the weighted tip Jacobian (0 without a tip task).
    SIGMA_MIN sigma_min: f64 [""] = |d| finite_or_zero(d.sigma_min);
    /// Damping λ² applied.
    DAMPING damping: f64 [""] = |d| d.damping;
    /// QP iterations.
    ITERATIONS iterations: u32 [""] = |d| d.iterations;
    /// QP stage time (loading and solving), s.
    SOLVE_TIME solve_time: f64 ["s"] log solve_time_us ["µs"] * 1e6 = |d| d.solve_time;
    /// Whole tick time, s.
    TICK_TIME tick_time: f64 ["s"] log tick_time_us ["µs"] * 1e6 = |d| d.tick_time;
    /// Smallest clearance to an obstacle within the influence distance, m; +∞ if nothing is within it (`near_pairs` is 0).
    MIN_CLEARANCE min_clearance: f64 ["m"] = |d| d.min_clearance;
    /// Capsule–obstacle pairs within the influence distance.
    NEAR_PAIRS near_pairs: u32 [""] = |d| d.near_pairs;
    /// Collision rows in the QP.
    COLLISION_ROWS collision_rows: u32 [""] = |d| d.collision_rows;
    /// Actuators at a travel bound (binding travel constraints).
    ACTIVE_TRAVEL active_travel: u32 [""] = |d| d.active.travel;
    /// Actuators at their rate limit.
    ACTIVE_RATE active_rate: u32 [""] = |d| d.active.rate;
    /// Binding shape-limit rows.
    ACTIVE_SHAPE active_shape: u32 [""] = |d| d.active.shape;
    /// Binding collision rows.
    ACTIVE_COLLISION active_collision: u32 [""] = |d| d.active.collision;
    /// Rows demanding a return from a violated limit were relaxed this tick.
    RELAXED relaxed: bool [""] = |d| d.relaxed;
    /// The tick took longer than its deadline.
    DEADLINE_EXCEEDED deadline_exceeded: bool [""] = |d| d.deadline_exceeded;
    /// Faults the monitor saw this tick, as bits (`FaultSet`; `WA_FAULT_*` in C).
    FAULTS faults: u32 [""] log fault_bits [""] * 1.0 = |d| d.faults.0;
    /// Actuators held because they stalled, bit i for actuator i.
    STALLED stalled: u32 [""] = |d| d.stalled;
    /// The period the travel, shape and collision bounds were planned for, s (longer than dt after late ticks).
    PLANNING_PERIOD planning_period: f64 ["s"] = |d| d.planning_period;
    /// Distance of the sensed (estimated) tip from the model's tip, m (0 without a tip estimate).
    TIP_MODEL_ERROR tip_model_error: f64 ["m"] = |d| d.sensing.tip_offset.norm();
    /// Angle of the estimated tip orientation from the model's, rad.
    TIP_ANGLE_ERROR tip_angle_error: f64 ["rad"] = |d| d.sensing.tip_angle;
    /// Largest offset of a sensed backbone point from the model, m.
    SHAPE_MODEL_ERROR shape_model_error: f64 ["m"] = |d| d.sensing.shape_offset;
    /// Age of the tip tracker's latest used reading, s; +∞ if none was ever used.
    TIP_SENSOR_AGE tip_sensor_age: f64 ["s"] = |d| d.sensing.tip_age;
    /// Age of the shape sensor's latest used reading, s; +∞ if none was ever used.
    SHAPE_SENSOR_AGE shape_sensor_age: f64 ["s"] = |d| d.sensing.shape_age;
    /// Margin added to the collision safe distance for the sensed estimate, m.
    SENSING_MARGIN sensing_margin: f64 ["m"] = |d| d.sensing.margin;
    /// The tasks held because a sensor is silent.
    SENSING_HOLD sensing_hold: bool [""] = |d| d.sensing.holding;
    /// Largest contact force the model predicts on an obstacle the arm may touch, N (0 if none is touched).
    CONTACT_FORCE contact_force: f64 ["N"] = |d| d.contact_force;
}

impl Field {
    /// The entry named `name` ([`Field::name`]), if any.
    pub fn named(name: &str) -> Option<&'static Field> {
        FIELDS.iter().find(|f| f.name == name)
    }
}

/// Diagnostics with a different, non-zero value in every published field: the fixture of the carriers' tests (the
/// C struct, the log's message), which check that each field arrives as itself and not as its neighbour.
#[doc(hidden)]
pub fn distinct_diagnostics() -> Diagnostics {
    use super::{ActiveConstraints, FaultSet};
    let mut d = Diagnostics {
        sigma_min: 0.031,
        damping: 0.0021,
        iterations: 9,
        solve_time: 1.25e-4,
        tick_time: 3.5e-4,
        deadline_exceeded: true,
        min_clearance: 0.017,
        near_pairs: 3,
        collision_rows: 5,
        relaxed: true,
        active: ActiveConstraints { travel: 1, rate: 2, shape: 4, collision: 6 },
        faults: FaultSet::LATE_TICK,
        stalled: 0b1010,
        planning_period: 0.004,
        contact_force: 12.5,
        ..Diagnostics::default()
    };
    d.sensing = super::sensing::SensingReport {
        tip_offset: nalgebra::Vector3::new(0.003, 0.0, -0.004),
        tip_angle: 0.015,
        shape_offset: 0.0061,
        tip_age: 0.0042,
        shape_age: 0.0125,
        margin: 0.0055,
        holding: true,
    };
    d.errors.position = 0.11;
    d.errors.orientation = 0.22;
    d.errors.point = 0.33;
    d.errors.curvature = 0.44;
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{ActiveConstraints, FaultSet};

    /// Names (in Rust and C, and in the log) are unique, docs and kinds are filled in, and `values` follows the
    /// table's order.
    #[test]
    fn the_table_is_consistent() {
        for (i, f) in FIELDS.iter().enumerate() {
            assert!(!f.doc.is_empty(), "{}", f.name);
            assert!(FIELDS[..i].iter().all(|g| g.name != f.name && g.log_name != f.log_name), "{} repeats", f.name);
            assert!(f.log_scale > 0.0 && f.log_scale.is_finite(), "{}", f.name);
            assert_eq!(Field::named(f.name), Some(f));
        }
        let t = Telemetry { iterations: 7, relaxed: true, contact_force: 0.25, ..Telemetry::default() };
        for (f, v) in FIELDS.iter().zip(t.values()) {
            assert_eq!(f.kind, v.kind(), "{}", f.name);
        }
        assert_eq!(t.values()[FIELDS.iter().position(|f| *f == ITERATIONS).unwrap()], Value::U32(7));
        assert_eq!(t.values()[FIELDS.iter().position(|f| *f == RELAXED).unwrap()], Value::Bool(true));
        assert_eq!(t.values()[FIELDS.len() - 1], Value::F64(0.25));
    }

    /// Each field reads its own quantity of the diagnostics; an absent σ_min is published as 0, and "nothing within
    /// the influence distance" as a clearance of +∞ (not 0, which would read as touching).
    #[test]
    fn fields_read_their_quantity() {
        let mut d = Diagnostics {
            sigma_min: f64::INFINITY,
            min_clearance: f64::INFINITY,
            solve_time: 1.5e-4,
            tick_time: 2.5e-4,
            active: ActiveConstraints { travel: 1, rate: 2, shape: 3, collision: 4 },
            faults: FaultSet::LATE_TICK,
            stalled: 0b101,
            ..Diagnostics::default()
        };
        d.errors.point = 0.125;
        d.errors.curvature = 0.5;
        let t = Telemetry::of(&d);
        assert_eq!((t.sigma_min, t.min_clearance), (0.0, f64::INFINITY));
        assert_eq!((t.solve_time, t.tick_time), (1.5e-4, 2.5e-4));
        assert_eq!((t.active_travel, t.active_rate, t.active_shape, t.active_collision), (1, 2, 3, 4));
        assert_eq!((t.faults, t.stalled), (FaultSet::LATE_TICK.0, 0b101));
        assert_eq!((t.point_error, t.curvature_error), (0.125, 0.5));
        d.min_clearance = -0.01;
        assert_eq!(Telemetry::of(&d).min_clearance, -0.01);
        assert_eq!((TICK_TIME.log_name, TICK_TIME.log_scale), ("tick_time_us", 1e6));
        assert_eq!((FAULTS.log_name, POSITION_ERROR.log_name), ("fault_bits", "position_error"));
        // Without a sensor: no model error, and the ages are "never" (+∞, not 0, which would read as fresh).
        let t = Telemetry::of(&d);
        assert_eq!((t.tip_model_error, t.shape_model_error, t.sensing_margin), (0.0, 0.0, 0.0));
        assert_eq!((t.tip_sensor_age, t.shape_sensor_age), (f64::INFINITY, f64::INFINITY));
        assert!(!t.sensing_hold);
        // With one: the tip error is the offset's length, each quantity its own.
        d.sensing.tip_offset = nalgebra::Vector3::new(0.003, 0.0, -0.004);
        d.sensing.tip_angle = 0.01;
        d.sensing.shape_offset = 0.02;
        d.sensing.tip_age = 0.004;
        d.sensing.margin = 0.005;
        d.sensing.holding = true;
        d.contact_force = 7.5;
        let t = Telemetry::of(&d);
        assert!((t.tip_model_error - 0.005).abs() < 1e-15, "{}", t.tip_model_error);
        assert_eq!((t.tip_angle_error, t.shape_model_error, t.tip_sensor_age), (0.01, 0.02, 0.004));
        assert_eq!(
            (t.shape_sensor_age, t.sensing_margin, t.sensing_hold, t.contact_force),
            (f64::INFINITY, 0.005, true, 7.5)
        );
    }
}
