//! What is wrong with an input other than a number outside its range: a value not in its
//! option's form, an option the rest of the configuration cannot take, an input file simrun
//! cannot use, an output that would overwrite a file.

use std::path::PathBuf;

/// An input simrun refuses, with the option (or file) it is about; one line when shown.
/// A number outside its option's range is [`super::OutOfRange`] instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Invalid {
    /// A value not in the form its option takes: `--size needs WxH, got "640"`.
    #[error("{option} needs {expected}, got {given:?}")]
    Form {
        /// The option, as typed (`--goal`), or what the value is (`a target`).
        option: String,
        /// The form it takes.
        expected: String,
        /// What was given.
        given: String,
    },
    /// An option that this configuration cannot take: it does not apply, goes against
    /// another, names what the model lacks, or was replaced.
    #[error("{why}")]
    Refused {
        /// The option, as typed.
        option: String,
        /// Why, in one line that names the option.
        why: String,
    },
    /// An input file that cannot be read or does not hold what it should.
    #[error("{why}")]
    File {
        /// The file (or folder).
        path: PathBuf,
        /// Why, in one line that names the file.
        why: String,
    },
    /// An output that exists and that simrun would overwrite.
    #[error("{option} {} exists: choose another name or remove it", path.display())]
    Exists {
        /// The option that names it.
        option: String,
        /// The file.
        path: PathBuf,
    },
}

impl Invalid {
    /// A value of `option` not in the form `expected`.
    pub fn form(option: impl Into<String>, expected: impl Into<String>, given: &str) -> Invalid {
        Invalid::Form {
            option: option.into(),
            expected: expected.into(),
            given: given.to_string(),
        }
    }

    /// `option` refused for the reason `why` (a line that names the option).
    pub fn refused(option: impl Into<String>, why: impl Into<String>) -> Invalid {
        Invalid::Refused {
            option: option.into(),
            why: why.into(),
        }
    }

    /// The input file `path` refused for the reason `why` (a line that names the file).
    pub fn file(path: impl Into<PathBuf>, why: impl Into<String>) -> Invalid {
        Invalid::File {
            path: path.into(),
            why: why.into(),
        }
    }

    /// The option the refusal is about, where it is about one.
    pub fn option(&self) -> Option<&str> {
        match self {
            Invalid::Form { option, .. }
            | Invalid::Refused { option, .. }
            | Invalid::Exists { option, .. } => Some(option),
            Invalid::File { .. } => None,
        }
    }
}
