//! Validation of everything read from shared memory: one error type naming the field and the rule.
//!
//! Nothing in shared memory is trusted (any local process can write there). Every message type
//! implements [`Validate`]; the ports of [`crate::ipc`] apply it to every message they hand out.

use crate::MAX_JOINTS;

/// A field of a message breaks a rule. `field` is the field's name as in the Rust struct
/// (`"q"`, `"skill"`, `"joint_names"`), `index` the element of an array field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ValidationError {
    /// A count or index lies outside its allowed range.
    #[error("field `{field}`: {value} is outside the allowed range {min}..={max}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The value found.
        value: u64,
        /// The smallest allowed value.
        min: u64,
        /// The largest allowed value.
        max: u64,
    },
    /// A floating-point value is NaN or infinite.
    #[error("field `{field}[{index}]`: value is not finite (NaN or infinite)")]
    NonFinite {
        /// The field.
        field: &'static str,
        /// The element (0 for a scalar field).
        index: usize,
    },
    /// A floating-point value is finite but outside its allowed range.
    #[error("field `{field}[{index}]`: {rule}")]
    BadValue {
        /// The field.
        field: &'static str,
        /// The element (0 for a scalar field).
        index: usize,
        /// The rule broken, for example "must lie in 0.05..=4".
        rule: &'static str,
    },
    /// A code field holds a value that is not one of its enum's values.
    #[error("field `{field}`: unknown code {value}")]
    UnknownCode {
        /// The field.
        field: &'static str,
        /// The value found.
        value: u32,
    },
    /// A text field has no NUL terminator within its capacity.
    #[error("field `{field}[{index}]`: text is not NUL-terminated within its {cap} bytes")]
    NotTerminated {
        /// The field.
        field: &'static str,
        /// The element of an array of names (0 for a single text field).
        index: usize,
        /// The capacity of the field in bytes.
        cap: usize,
    },
    /// A text field is not valid UTF-8.
    #[error("field `{field}[{index}]`: text is not valid UTF-8")]
    InvalidUtf8 {
        /// The field.
        field: &'static str,
        /// The element of an array of names (0 for a single text field).
        index: usize,
    },
    /// A name breaks the naming rules.
    #[error("field `{field}[{index}]`: {rule}")]
    BadName {
        /// The field.
        field: &'static str,
        /// The element of an array of names (0 for a single name).
        index: usize,
        /// The rule broken.
        rule: &'static str,
    },
    /// Fields disagree with each other.
    #[error("field `{field}`: {rule}")]
    Inconsistent {
        /// The field.
        field: &'static str,
        /// The rule broken.
        rule: &'static str,
    },
}

/// A message that can check every rule of its fields.
pub trait Validate {
    /// Checks every field; `Ok` means the message can be used as it is.
    fn validate(&self) -> Result<(), ValidationError>;
}

/// Checks `1 <= count <= MAX_JOINTS` and returns it as a usize.
pub fn joint_count(count: u32, field: &'static str) -> Result<usize, ValidationError> {
    in_range(u64::from(count), 1, MAX_JOINTS as u64, field).map(|c| c as usize)
}

/// Checks `min <= value <= max`.
pub fn in_range(
    value: u64,
    min: u64,
    max: u64,
    field: &'static str,
) -> Result<u64, ValidationError> {
    if value < min || value > max {
        return Err(ValidationError::OutOfRange {
            field,
            value,
            min,
            max,
        });
    }
    Ok(value)
}

/// Checks that every value of `values` is finite.
pub fn finite(values: &[f64], field: &'static str) -> Result<(), ValidationError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ValidationError::NonFinite { field, index }),
        None => Ok(()),
    }
}

/// Checks that a 0/1 flag field is 0 or 1 and returns it as a bool.
pub fn flag(value: u32, field: &'static str) -> Result<bool, ValidationError> {
    in_range(u64::from(value), 0, 1, field).map(|v| v == 1)
}
