//! The one typed error of the library. User data never panics: every loader, builder and writer
//! reports what was wrong and where through [`Error`].

use std::path::PathBuf;

/// Everything that can go wrong in dynray on user input or I/O.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A scene file was read but its content is invalid.
    #[error("{path}: {message}")]
    InvalidFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A scene (procedural, loaded or built by the user) violates an invariant.
    #[error("invalid scene: {0}")]
    InvalidScene(String),
    /// A parameter passed to the library is out of range.
    #[error("invalid argument `{name}`: {message}")]
    InvalidArgument {
        /// The parameter's name.
        name: &'static str,
        /// Why its value is refused.
        message: String,
    },
    /// A feature the input needs is not supported (an extension, a primitive mode, ...).
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// An allocation would exceed the memory budget ([`crate::budget`]).
    #[error("{what} needs about {} but the memory budget is {} (raise it with --max-memory, or reduce the scene or image)", crate::budget::human(*bytes), crate::budget::human(*budget))]
    MemoryBudget {
        /// What would have been allocated (names the scene or the film).
        what: String,
        /// The estimate, in bytes.
        bytes: u64,
        /// The budget in force, in bytes.
        budget: u64,
    },
    /// Writing an image failed.
    #[error("image output {path}: {message}")]
    Image {
        /// The output file.
        path: PathBuf,
        /// What the encoder said.
        message: String,
    },
}

/// `Result` with dynray's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    /// An invalid-content error on `path`.
    pub fn invalid_file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::InvalidFile {
            path: path.into(),
            message: message.into(),
        }
    }
    /// An out-of-range argument.
    pub fn arg(name: &'static str, message: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name,
            message: message.into(),
        }
    }
}
