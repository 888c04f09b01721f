//! The crate's one error type.

use std::fmt;

/// Everything that can go wrong when configuring or running the library.
///
/// `Copy` on purpose (as in OpEn): errors carry only static names and numbers, so they can be
/// returned from the hot loop and compared in tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Error {
    /// A number that must be finite is NaN or infinite.
    NonFinite {
        /// What the number is.
        what: &'static str,
    },
    /// A parameter half-width `Δp_max,i` (or a generator) is zero, negative or non-finite.
    NonPositiveUncertainty {
        /// Index of the offending parameter.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Superquadric order `k` below 1 (or NaN).
    InvalidOrder {
        /// The order given.
        k: f64,
    },
    /// Two sizes that must agree do not.
    DimensionMismatch {
        /// What was measured.
        what: &'static str,
        /// Size required.
        expected: usize,
        /// Size given.
        got: usize,
    },
    /// The horizon `t_f` is zero, negative or not finite.
    NonPositiveHorizon {
        /// The horizon given.
        tf: f64,
    },
    /// The time step is zero, negative or not finite.
    NonPositiveStep {
        /// The step given.
        ts: f64,
    },
    /// `t_f / t_s` is not an integer.
    StepDoesNotDivideHorizon {
        /// Horizon.
        tf: f64,
        /// Step.
        ts: f64,
    },
    /// A count that must be positive is zero.
    Zero {
        /// What was counted.
        what: &'static str,
    },
    /// A value is outside its admissible range.
    OutOfRange {
        /// What the value is.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A limit no trajectory can meet (e.g. a non-positive actuator limit).
    ImpossibleLimit {
        /// Index of the limit.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The closed loop is not affine in the reference, so the superposition path
    /// ([`crate::scoring::AffineModel`]) does not apply: a probe rollout deviated from the superposition by
    /// this much, relative to the largest magnitude of the same output.
    NotAffine {
        /// Largest relative deviation found.
        deviation: f64,
    },
    /// The system does not provide what was asked (e.g. a hand-written tangent).
    Unsupported {
        /// What is missing.
        what: &'static str,
    },
    /// A simulation produced NaN or infinity at the given sample.
    Diverged {
        /// Sample index where the state or input stopped being finite.
        sample: usize,
    },
    /// A search gave up before finding enough of what it looked for.
    Exhausted {
        /// What was looked for.
        what: &'static str,
        /// How many were found.
        found: usize,
        /// How many were wanted.
        wanted: usize,
        /// Attempts made.
        attempts: usize,
    },
    /// A value given for a setting (a command-line flag, a constructor argument) is not what
    /// the setting needs: NaN or infinite, negative where it must not be, and so on.
    InvalidValue {
        /// The setting (for a flag, its name, e.g. `--payload-mass (kg)`).
        what: &'static str,
        /// What it must be, e.g. `a finite number >= 0`.
        requirement: &'static str,
        /// The value given.
        value: f64,
    },
    /// An uncertainty half-width larger than its nominal value, which would make a quantity
    /// that must stay non-negative (a mass, a friction) negative at a vertex of the box.
    DeltaExceedsNominal {
        /// The half-width's setting (e.g. `--payload-mass-delta (kg)`).
        what: &'static str,
        /// The half-width.
        delta: f64,
        /// The nominal value's setting (e.g. `--payload-mass`).
        nominal_what: &'static str,
        /// The nominal value.
        nominal: f64,
    },
    /// More free coordinates than the planner takes: an iteration's cost grows with them, up
    /// to the `O(n³)` of its covariance update (an `n × n` eigendecomposition and products),
    /// minutes per iteration for thousands of coordinates.
    TooManyFreeCoordinates {
        /// Free coordinates of the reference.
        n: usize,
        /// The largest number accepted ([`crate::planner::MAX_FREE_COORDINATES`]).
        max: usize,
    },
    /// An export period that is not a positive whole multiple of the sample time dividing the
    /// horizon ([`crate::record::export`]).
    ExportPeriod {
        /// The period asked for (s).
        period: f64,
        /// The controller's sample time `t_s` (s).
        ts: f64,
        /// The horizon `t_f` (s).
        tf: f64,
    },
    /// Writing a log or summary failed.
    Io {
        /// What was being written.
        what: &'static str,
        /// The operating-system error kind.
        kind: std::io::ErrorKind,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::NonFinite { what } => write!(f, "{what} must be finite (got NaN or infinity)"),
            Error::NonPositiveUncertainty { index, value } => write!(
                f,
                "uncertainty half-width {index} must be positive and finite (got {value})"
            ),
            Error::InvalidOrder { k } => write!(f, "superquadric order k must be >= 1 (got {k})"),
            Error::DimensionMismatch {
                what,
                expected,
                got,
            } => write!(f, "{what}: expected {expected} entries, got {got}"),
            Error::NonPositiveHorizon { tf } => {
                write!(f, "horizon t_f must be positive and finite (got {tf})")
            }
            Error::NonPositiveStep { ts } => {
                write!(f, "time step must be positive and finite (got {ts})")
            }
            Error::StepDoesNotDivideHorizon { tf, ts } => write!(
                f,
                "time step {ts} does not divide the horizon {tf} into a whole number of steps"
            ),
            Error::Zero { what } => write!(f, "{what} must be at least 1"),
            Error::OutOfRange { what, value } => write!(f, "{what} is out of range (got {value})"),
            Error::ImpossibleLimit { index, value } => write!(
                f,
                "limit {index} = {value} cannot be met by any trajectory (must be positive)"
            ),
            Error::NotAffine { deviation } => write!(
                f,
                "the closed loop is not affine in the reference (relative deviation {deviation:.3e})"
            ),
            Error::Unsupported { what } => write!(f, "not supported: {what}"),
            Error::Diverged { sample } => {
                write!(
                    f,
                    "simulation diverged (non-finite state) at sample {sample}"
                )
            }
            Error::Exhausted {
                what,
                found,
                wanted,
                attempts,
            } => write!(
                f,
                "only {found} of {wanted} {what} found in {attempts} attempts"
            ),
            Error::InvalidValue {
                what,
                requirement,
                value,
            } => write!(f, "{what} must be {requirement}, got {value}"),
            Error::DeltaExceedsNominal {
                what,
                delta,
                nominal_what,
                nominal,
            } => write!(
                f,
                "{what} = {delta} exceeds {nominal_what} = {nominal}: the value would be negative at a vertex of the box"
            ),
            Error::TooManyFreeCoordinates { n, max } => write!(
                f,
                "{n} free coordinates are more than the planner takes ({max}, which keeps a run at seconds): an iteration costs up to O(n^3) in them (the covariance update), minutes each for thousands"
            ),
            Error::ExportPeriod { period, ts, tf } => write!(
                f,
                "export period {period} s must be a positive whole multiple of the sample time {ts} s that divides the horizon {tf} s"
            ),
            Error::Io { what, kind } => write!(f, "could not write {what}: {kind}"),
        }
    }
}

impl std::error::Error for Error {}

impl Error {
    /// An I/O error while writing `what`.
    pub fn io(what: &'static str, e: &std::io::Error) -> Self {
        Error::Io {
            what,
            kind: e.kind(),
        }
    }
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// `Ok(())` when every value is finite, else [`Error::NonFinite`].
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite { what })
    }
}

/// `Ok(())` when the length matches, else [`Error::DimensionMismatch`].
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what,
            expected,
            got,
        })
    }
}
