//! The error of building a deformation from invalid parameters.

use thiserror::Error;

/// Why a set of parameters does not describe a valid deformation.
///
/// Every variant names the field (as a dotted path such as `deform[2].tool.radius`
/// when it comes from a recipe), the value that was given and what is allowed.
#[derive(Clone, Debug, PartialEq, Error)]
#[non_exhaustive]
pub enum ParamError {
    /// A number is NaN or infinite.
    #[error("`{field}` must be finite, got {value}")]
    NotFinite {
        /// The field that holds the value.
        field: String,
        /// The value that was given.
        value: f64,
    },
    /// A number lies outside the interval the technique allows.
    #[error("`{field}` = {value} is out of range: {allowed}")]
    OutOfRange {
        /// The field that holds the value.
        field: String,
        /// The value that was given.
        value: f64,
        /// What is allowed, in words.
        allowed: String,
    },
    /// A structural problem: a zero-length axis, frames that are not orthonormal,
    /// lists of different lengths.
    #[error("`{field}`: {message}")]
    Invalid {
        /// The field at fault.
        field: String,
        /// What is wrong and how to fix it.
        message: String,
    },
}

impl ParamError {
    /// The same error with `prefix.` put before its field path.
    #[must_use]
    pub fn at(self, prefix: &str) -> Self {
        let join = |f: String| {
            if f.is_empty() {
                prefix.to_string()
            } else {
                format!("{prefix}.{f}")
            }
        };
        match self {
            Self::NotFinite { field, value } => Self::NotFinite { field: join(field), value },
            Self::OutOfRange { field, value, allowed } => Self::OutOfRange { field: join(field), value, allowed },
            Self::Invalid { field, message } => Self::Invalid { field: join(field), message },
        }
    }

    /// The dotted path of the field at fault.
    #[must_use]
    pub fn field(&self) -> &str {
        match self {
            Self::NotFinite { field, .. } | Self::OutOfRange { field, .. } | Self::Invalid { field, .. } => field,
        }
    }

    /// An [`ParamError::Invalid`] error.
    pub fn invalid(field: &str, message: impl Into<String>) -> Self {
        Self::Invalid { field: field.to_string(), message: message.into() }
    }

    /// An [`ParamError::OutOfRange`] error.
    pub fn out_of_range(field: &str, value: f64, allowed: impl Into<String>) -> Self {
        Self::OutOfRange { field: field.to_string(), value, allowed: allowed.into() }
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<f64, ParamError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ParamError::NotFinite { field: field.to_string(), value })
    }
}

/// Checks that every component of `value` is finite.
pub(crate) fn finite3(field: &str, value: [f64; 3]) -> Result<glam::DVec3, ParamError> {
    for (i, v) in value.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *v)?;
    }
    Ok(glam::DVec3::from_array(value))
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, ParamError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(ParamError::out_of_range(field, value, "must be > 0"))
    }
}

/// Checks that `value` is finite and not zero, and returns it normalised.
pub(crate) fn direction(field: &str, value: [f64; 3]) -> Result<glam::DVec3, ParamError> {
    let v = finite3(field, value)?;
    v.try_normalize()
        .filter(|_| v.length() > 1e-12)
        .ok_or_else(|| ParamError::invalid(field, "must be a non-zero vector"))
}

/// Checks that `range = [a, b]` is finite with `a < b`.
pub(crate) fn interval(field: &str, range: [f64; 2]) -> Result<(f64, f64), ParamError> {
    finite(&format!("{field}[0]"), range[0])?;
    finite(&format!("{field}[1]"), range[1])?;
    if range[0] < range[1] {
        Ok((range[0], range[1]))
    } else {
        Err(ParamError::invalid(
            field,
            format!("must be [start, end] with start < end, got [{}, {}]", range[0], range[1]),
        ))
    }
}

/// Finite points from a recipe list, named `field[i]` when not.
pub(crate) fn points(field: &str, list: &[[f64; 3]]) -> Result<Vec<glam::DVec3>, ParamError> {
    list.iter().enumerate().map(|(i, p)| finite3(&format!("{field}[{i}]"), *p)).collect()
}

/// An index given as a number in a recipe row: an integer in 0..below.
pub(crate) fn index(field: &str, value: f64, below: usize) -> Result<usize, ParamError> {
    if value.fract() == 0.0 && value >= 0.0 && (value as usize) < below {
        Ok(value as usize)
    } else {
        Err(ParamError::out_of_range(field, value, format!("an integer index in 0..{below}")))
    }
}
