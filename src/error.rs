//! The library's error type. Every variant that comes from a file names the file.

use std::path::PathBuf;

use crate::geometry::NeighborError;

/// Errors raised by pccn's library code.
#[derive(Debug, thiserror::Error)]
pub enum PccnError {
    /// Neighbour search rejected its input.
    #[error(transparent)]
    Neighbors(#[from] NeighborError),

    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },

    /// A file was read but its contents are not what the format requires.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where in the file when known.
        message: String,
    },

    /// Something pccn does not do (yet), said plainly.
    #[error("{0}")]
    Unsupported(String),

    /// An experiment file or the data it points at is wrong (boxed: it is the largest error).
    #[error(transparent)]
    Config(Box<crate::config::ConfigError>),

    /// A device name that pccn does not know.
    #[error("unknown device `{name}` (expected one of: {expected})")]
    UnknownDevice {
        /// The name as written.
        name: String,
        /// The names pccn knows, listed.
        expected: String,
    },

    /// A device that this build or this machine does not have, and why.
    #[error("device {device} is not available: {reason}")]
    DeviceUnavailable {
        /// The device as named (`cuda:1`).
        device: String,
        /// What is missing.
        reason: String,
    },
}

impl PccnError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        PccnError::Io { path: path.into(), source }
    }

    /// A format error for `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        PccnError::Format { path: path.into(), message: message.into() }
    }
}

impl From<crate::config::ConfigError> for PccnError {
    fn from(error: crate::config::ConfigError) -> Self {
        PccnError::Config(Box::new(error))
    }
}

/// Result with [`PccnError`].
pub type Result<T, E = PccnError> = std::result::Result<T, E>;
