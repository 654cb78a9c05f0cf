//! The library's error type. Every variant that comes from a file names the file.

use std::path::PathBuf;

use crate::geometry::NeighborError;

/// Errors raised by pccn's library code.
#[derive(Debug, thiserror::Error)]
pub enum PccnError {
    /// Neighbour search rejected its input.
    #[error(transparent)]
    Neighbors(#[from] NeighborError),

    /// Reading or writing a file failed. The operating system's words are in the message, not
    /// in `source()`, so a chain printed whole (`{:#}`) says them once.
    #[error("{path}: {error}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        error: std::io::Error,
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
        PccnError::Io { path: path.into(), error: source }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_io_error_printed_as_a_chain_says_the_reason_once() {
        let error = anyhow::Error::from(PccnError::io("scan.las", std::io::Error::from(std::io::ErrorKind::NotFound)));
        let reason = std::io::Error::from(std::io::ErrorKind::NotFound).to_string();
        let chain = format!("{error:#}");
        assert!(chain.starts_with("scan.las: "), "{chain}");
        assert_eq!(chain.matches(&reason).count(), 1, "{chain}");
    }
}
