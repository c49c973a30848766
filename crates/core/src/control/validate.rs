//! Field checks shared by every configuration of the controller (its own and the monitor's), so that each message
//! names the field and its value in the same words.

/// `Ok` if `v` is positive and finite, else an error naming the field `name` and the value.
pub(super) fn positive(v: f64, name: &str) -> Result<(), String> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(format!("{name} = {v} must be positive and finite")) }
}
