//! Errors of job configs and job runs.
//!
//! A [`ConfigError`] names the dotted field at fault; a [`JobError`] says whether
//! retrying the same run could help.

/// A config that does not fit its kind's schema.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{message}", field.as_deref().map(|f| format!("{f}: ")).unwrap_or_default())]
pub struct ConfigError {
    /// The dotted path of the offending field, when one is known.
    pub field: Option<String>,
    /// What is wrong, in words.
    pub message: String,
}

impl ConfigError {
    /// An error about one field.
    pub fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: Some(field.into()), message: message.into() }
    }

    /// An error about the config as a whole.
    pub fn whole(message: impl Into<String>) -> Self {
        Self { field: None, message: message.into() }
    }

    /// Checks `value` lies in `range` (NaN never does), naming `field` and the range.
    pub fn check_range<T: PartialOrd + std::fmt::Display>(
        field: &str,
        value: T,
        range: std::ops::RangeInclusive<T>,
    ) -> Result<(), Self> {
        match range.contains(&value) {
            true => Ok(()),
            false => Err(Self::field(field, format!("{value} is outside {}..={}", range.start(), range.end()))),
        }
    }

    /// Checks `0 < value <= max` (NaN never is), naming `field`.
    pub fn check_positive(field: &str, value: f64, max: f64) -> Result<(), Self> {
        match 0.0 < value && value <= max {
            true => Ok(()),
            false => Err(Self::field(field, format!("{value} is outside (0, {max}]: must be positive, at most {max}"))),
        }
    }

    /// Prefixes the field path, e.g. with `base` or the grid key that produced it.
    #[must_use]
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = Some(match self.field {
            Some(field) => format!("{prefix}.{field}"),
            None => prefix.to_owned(),
        });
        self
    }
}

/// Why a job run did not produce an output.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The config passed validation but cannot run (a dataset path that does not
    /// exist, say); retrying cannot help.
    #[error("invalid input: {0}")]
    Input(String),
    /// The run noticed its cancel flag and stopped.
    #[error("cancelled")]
    Cancelled,
    /// Anything else; a retry may succeed.
    #[error("{0}")]
    Failed(String),
    /// An I/O failure (disk, cache); a retry may succeed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The coordinator could not be reached to store or fetch an artifact, even after
    /// retrying: the worker gives the lease back, and the run does not lose an attempt.
    #[error("coordinator unreachable: {0}")]
    Unreachable(String),
}

impl JobError {
    /// Whether the queue should try the run again.
    pub fn is_retryable(&self) -> bool {
        matches!(self, Self::Failed(_) | Self::Io(_))
    }
}
