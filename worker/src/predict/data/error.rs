//! Errors of the dataset loaders: a missing dataset, unreadable or malformed files.
//! Part of the data pipeline for the paper's Section VI-B benchmarks.
//!
//! Every variant names the path at fault, and parse errors also name the line, so a
//! job that fails on its data says exactly which file to look at.

use std::path::PathBuf;

/// Why a dataset could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The dataset's directory or file does not exist.
    #[error("dataset not found: {} ({what})", path.display())]
    Missing {
        /// The path that was looked for.
        path: PathBuf,
        /// What was expected there, e.g. `ETH-UCY scene directory`.
        what: String,
    },
    /// A file or directory exists but could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path being read.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A line of a data file does not fit the format.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The 1-based line number.
        line: usize,
        /// What is wrong, in words.
        message: String,
    },
    /// A file as a whole does not fit the protocol (no frame step can be derived,
    /// no windows at all where some are required, and the like).
    #[error("{}: {message}", path.display())]
    Format {
        /// The file or directory.
        path: PathBuf,
        /// What is wrong, in words.
        message: String,
    },
    /// The dataset config asks for something the dataset does not have.
    #[error("dataset.{field}: {message}")]
    Config {
        /// The config field at fault, without the `dataset.` prefix.
        field: &'static str,
        /// What is wrong, in words.
        message: String,
    },
}

impl DataError {
    pub(crate) fn parse(path: &std::path::Path, line: usize, message: impl Into<String>) -> Self {
        Self::Parse { path: path.to_owned(), line, message: message.into() }
    }

    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io { path: path.to_owned(), source }
    }

    pub(crate) fn format(path: &std::path::Path, message: impl Into<String>) -> Self {
        Self::Format { path: path.to_owned(), message: message.into() }
    }
}
