//! What the MuJoCo wrapper can fail at, in its own terms.

/// Why a call into the wrapper failed. The crate's [`crate::Error`] takes each variant as
/// the matching one of its own.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The model cannot be read, compiled or saved.
    #[error("{0}")]
    Model(String),
    /// No headless OpenGL context.
    #[error("{0}")]
    Gl(String),
    /// The installation is inconsistent (library and header versions).
    #[error("{0}")]
    Setup(String),
    /// A value the wrapper refuses before it reaches MuJoCo (a frame size, say).
    #[error("{0}")]
    Invalid(String),
}
