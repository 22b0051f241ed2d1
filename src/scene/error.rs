//! Why a scene could not be read: the file, its TOML, or the [`Problem`]s validation found.

use std::fmt;
use std::path::PathBuf;

/// One thing wrong with a scene: the dotted key, its value and what would be allowed.
/// Displayed as `material.mu = -0.1: allowed μ ≥ 0`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Problem {
    /// Dotted path of the key, e.g. `material.mu` or `stages[2].sigma1`.
    pub key: String,
    pub value: String,
    pub allowed: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: allowed {}", self.key, self.value, self.allowed)
    }
}

/// Why a scene could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The message leaves the reason to `source()`, so that a chain printer (anyhow's `{:#}`)
    /// shows it once.
    #[error("cannot read scene file {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "scene file {} is empty: a scene needs at least one [[stages]] table \
         (see scenes/README.md)",
        path.display()
    )]
    Empty { path: PathBuf },
    #[error("cannot parse scene {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("scene {origin} is invalid:{}", list_problems(problems))]
    Invalid {
        origin: String,
        problems: Vec<Problem>,
    },
}

fn list_problems(problems: &[Problem]) -> String {
    problems.iter().map(|p| format!("\n  - {p}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn problem_display() {
        let p = Problem {
            key: "material.mu".into(),
            value: "-0.1".into(),
            allowed: "μ ≥ 0".into(),
        };
        assert_eq!(p.to_string(), "material.mu = -0.1: allowed μ ≥ 0");
    }
}
