//! One diagnostic type for spec, design and build errors: a located message that renders the
//! same everywhere (`file:line:col: error: message (key `k`)`), whether the CLI prints it, a
//! build script fails with it, or `--json` reports it.

use std::fmt;

/// One problem: the file, where in it, the spec key it concerns, and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// The file (or `builtin:<name>`), when known.
    pub file: Option<String>,
    /// 1-based line and column in the file, when known.
    pub location: Option<(usize, usize)>,
    /// The spec key path (`mechanics.omega_n`), when the problem concerns one.
    pub key: Option<String>,
    /// What is wrong, and where possible what to write instead.
    pub message: String,
}

impl Diagnostic {
    /// A diagnostic with only a message.
    pub fn new(message: impl Into<String>) -> Self {
        Diagnostic {
            file: None,
            location: None,
            key: None,
            message: message.into(),
        }
    }

    /// The same, in `file`.
    pub fn in_file(mut self, file: impl Into<String>) -> Self {
        self.file = Some(file.into());
        self
    }
}

impl fmt::Display for Diagnostic {
    /// `file:line:col: error: message (key `k`)`, leaving out what is unknown.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.file, self.location) {
            (Some(file), Some((l, c))) => write!(f, "{file}:{l}:{c}: ")?,
            (Some(file), None) => write!(f, "{file}: ")?,
            (None, Some((l, c))) => write!(f, "{l}:{c}: ")?,
            (None, None) => {}
        }
        write!(f, "error: {}", self.message)?;
        if let Some(k) = self.key.as_deref().filter(|k| !k.is_empty()) {
            write!(f, " (key `{k}`)")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostic {}

impl crate::spec::SpecError {
    /// This error as a [`Diagnostic`] in `file`.
    pub fn diagnostic(&self, file: &str) -> Diagnostic {
        Diagnostic {
            file: Some(file.to_string()),
            location: Some((self.line, self.column)),
            key: Some(self.key.clone()),
            message: self.message.clone(),
        }
    }
}

impl crate::design::DesignError {
    /// This error as a [`Diagnostic`] in `file`.
    pub fn diagnostic(&self, file: &str) -> Diagnostic {
        Diagnostic {
            file: Some(file.to_string()),
            location: self.location,
            key: Some(self.key.clone()),
            message: self.message.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_like_the_cli() {
        let d = Diagnostic {
            file: Some("dev.toml".into()),
            location: Some((3, 7)),
            key: Some("mechanics.k".into()),
            message: "must be > 0".into(),
        };
        assert_eq!(
            d.to_string(),
            "dev.toml:3:7: error: must be > 0 (key `mechanics.k`)"
        );
        assert_eq!(
            Diagnostic::new("no OUT_DIR")
                .in_file("build.rs")
                .to_string(),
            "build.rs: error: no OUT_DIR"
        );
    }
}
