//! The sim crate's errors: a setting out of its range or not one of its names, or nothing to
//! run. Each names the setting as the `robopack` flag that sets it, so that the command line
//! reports it as it is.

/// An invalid setting of an experiment built on the simulator ([`crate::collect`],
/// [`crate::push_response`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A number outside its range; `range` is written as it reads in the message (`(0, 240]`).
    #[error("{flag} must be in {range}, got {value}")]
    OutOfRange { flag: &'static str, range: &'static str, value: String },
    /// A stiffness or other quantity that must be finite and positive.
    #[error("{flag} must be positive, got {value}")]
    NotPositive { flag: &'static str, value: String },
    /// A name that is not one of the setting's choices (`expected` lists them).
    #[error("{flag} must be {expected}, got '{name}'")]
    UnknownName { flag: &'static str, expected: &'static str, name: String },
    /// A task name that is not one of the paper's two.
    #[error("--task {0}: expected box_pushing or dense_packing")]
    UnknownTask(String),
    /// No episode to run: `what` is what was asked for (`collect`, `run`), `flags` the settings
    /// that made it empty.
    #[error("nothing to {what} ({flags})")]
    Nothing { what: &'static str, flags: &'static str },
}
