//! Checks of numbers a user gives (command-line flags, constructor arguments), each returning
//! the value or an [`Error::InvalidValue`] / [`Error::DeltaExceedsNominal`] that names the
//! setting, so that NaN, an infinity or a negative mass is refused where it is read instead
//! of silently changing the problem (a NaN payload mass used to plan without a payload).
//!
//! ```
//! use sensitivity_tubes::check;
//! assert_eq!(check::non_negative("--payload-mass (kg)", 2.0), Ok(2.0));
//! let e = check::non_negative("--payload-mass (kg)", f64::NAN).unwrap_err();
//! assert_eq!(e.to_string(), "--payload-mass (kg) must be a finite number >= 0, got NaN");
//! ```

use crate::error::{Error, Result};

/// `value` when it is finite.
///
/// Errors: [`Error::InvalidValue`] naming `what`.
pub fn finite(what: &'static str, value: f64) -> Result<f64> {
    require(what, "a finite number", value, value.is_finite())
}

/// `Ok` when every value is finite.
///
/// Errors: [`Error::InvalidValue`] naming `what` with the first value that is not.
pub fn all_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&v) => Err(Error::InvalidValue {
            what,
            requirement: "a list of finite numbers",
            value: v,
        }),
        None => Ok(()),
    }
}

/// `value` when it is finite and `≥ 0` (a mass, a friction, an armature, a half-width).
///
/// Errors: [`Error::InvalidValue`] naming `what`.
pub fn non_negative(what: &'static str, value: f64) -> Result<f64> {
    require(
        what,
        "a finite number >= 0",
        value,
        value.is_finite() && value >= 0.0,
    )
}

/// `value` when it is finite and `> 0` (a time step, a horizon, a length).
///
/// Errors: [`Error::InvalidValue`] naming `what`.
pub fn positive(what: &'static str, value: f64) -> Result<f64> {
    require(
        what,
        "a finite number > 0",
        value,
        value.is_finite() && value > 0.0,
    )
}

/// `value` when it is a relative half-width in `[0, 1)`: at 100 % or more, a quantity scaled
/// by `1 − value` at a vertex of the box (a link's mass, with its first and second moments)
/// reaches zero or below.
///
/// Errors: [`Error::InvalidValue`] naming `what`.
pub fn relative_half_width(what: &'static str, value: f64) -> Result<f64> {
    require(
        what,
        "a finite fraction in [0, 1) (0 % up to below 100 %)",
        value,
        value.is_finite() && (0.0..1.0).contains(&value),
    )
}

/// `value` when it is in the open interval `(0, 1)` (a confidence, a probability).
///
/// Errors: [`Error::InvalidValue`] naming `what`.
pub fn open_unit_interval(what: &'static str, value: f64) -> Result<f64> {
    require(
        what,
        "a number in (0, 1)",
        value,
        value > 0.0 && value < 1.0,
    )
}

/// `delta` when it is a finite half-width `0 ≤ delta ≤ nominal` of a quantity that must stay
/// non-negative: its smallest value in the box, `nominal − delta`, is then `≥ 0`.
///
/// Errors: [`Error::InvalidValue`] for a negative or non-finite `delta` (or `nominal`),
/// [`Error::DeltaExceedsNominal`] for `delta > nominal`.
pub fn half_width_within(
    what: &'static str,
    delta: f64,
    nominal_what: &'static str,
    nominal: f64,
) -> Result<f64> {
    non_negative(what, delta)?;
    non_negative(nominal_what, nominal)?;
    if delta > nominal {
        return Err(Error::DeltaExceedsNominal {
            what,
            delta,
            nominal_what,
            nominal,
        });
    }
    Ok(delta)
}

fn require(what: &'static str, requirement: &'static str, value: f64, ok: bool) -> Result<f64> {
    if ok {
        Ok(value)
    } else {
        Err(Error::InvalidValue {
            what,
            requirement,
            value,
        })
    }
}
