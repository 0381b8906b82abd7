//! Scenario errors: one line each, naming the file, the place in it and the fix.

use std::fmt;
use std::path::PathBuf;

/// Why a scenario could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read the scenario file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The bytes are not UTF-8 text.
    #[error("{}:{}:{}: byte {offset} is not UTF-8 text; a scenario is a TOML text file", path.display(), line_col.0, line_col.1)]
    NotText {
        /// The file.
        path: PathBuf,
        /// 1-based line and column of the first invalid byte.
        line_col: (usize, usize),
        /// Offset of the first invalid byte.
        offset: usize,
    },
    /// A file of the other kind: a TAMP problem given where a cell scenario is read, or the
    /// other way round.
    #[error("{}: this is {what}, not {expected}; {fix}", path.display())]
    WrongKind {
        /// The file.
        path: PathBuf,
        /// What the file is.
        what: &'static str,
        /// What was asked for.
        expected: &'static str,
        /// Which command reads it.
        fix: &'static str,
    },
    /// The file is empty or holds only comments.
    #[error("{}: the file is empty; a scenario needs at least `name`, [robot] and [cell] (see scenarios/README.md)", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// TOML syntax, or a value of the wrong type, a missing or unknown field.
    #[error("{location}: {message}")]
    Parse {
        /// Where.
        location: Location,
        /// What is wrong.
        message: String,
    },
    /// The scenario is well formed but not physically or logically valid.
    #[error("{location}: {message}; fix: {fix}")]
    Invalid {
        /// Where.
        location: Location,
        /// What is wrong.
        message: String,
        /// How to mend it.
        fix: String,
    },
}

impl ScenarioError {
    /// The file the error is about.
    pub fn file(&self) -> &std::path::Path {
        match self {
            ScenarioError::Io { path, .. }
            | ScenarioError::NotText { path, .. }
            | ScenarioError::WrongKind { path, .. }
            | ScenarioError::Empty { path } => path,
            ScenarioError::Parse { location, .. } | ScenarioError::Invalid { location, .. } => {
                &location.path
            }
        }
    }

    /// The dotted field it is about, when known.
    pub fn field(&self) -> Option<&str> {
        match self {
            ScenarioError::Parse { location, .. } | ScenarioError::Invalid { location, .. } => {
                location.field.as_deref()
            }
            _ => None,
        }
    }
}

/// A place in a scenario file: path, 1-based line and column when known, field path when known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file (or `<inline>`).
    pub path: PathBuf,
    /// 1-based line and column.
    pub line_col: Option<(usize, usize)>,
    /// Dotted field path.
    pub field: Option<String>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some((line, col)) = self.line_col {
            write!(f, ":{line}:{col}")?;
        }
        if let Some(field) = &self.field {
            write!(f, ": field `{field}`")?;
        }
        Ok(())
    }
}

/// 1-based line and column of a byte offset.
pub(crate) fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = &src[..floor_char_boundary(src, offset)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}
