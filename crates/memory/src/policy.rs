//! [`MemoryPolicy`]: when the memory queue enters the decision input.
//!
//! The paper's rule (`WhenFull`): `r_t = F(ld_t, gs_t)` while `f_t = 0`, and
//! `r_t = F(ld_t, gs_t, Q_t)` once `f_t = 1`. `Always` and `Never` are ablations.

use crate::{MemoryError, MemoryQueue};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// When the memory queue is given to the decision model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MemoryPolicy {
    /// Only once the queue is full (the paper's default).
    #[default]
    WhenFull,
    /// Whenever the queue holds at least one entry.
    Always,
    /// Never (memory-less ablation).
    Never,
}

impl MemoryPolicy {
    /// Whether the queue's entries enter the decision input at this step.
    ///
    /// `Always` with an empty queue is false: there is nothing to include.
    pub fn include<T>(&self, q: &MemoryQueue<T>) -> bool {
        match self {
            MemoryPolicy::WhenFull => q.is_full(),
            MemoryPolicy::Always => !q.is_empty(),
            MemoryPolicy::Never => false,
        }
    }

    /// The name used in configs and on the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            MemoryPolicy::WhenFull => "when-full",
            MemoryPolicy::Always => "always",
            MemoryPolicy::Never => "never",
        }
    }
}

impl fmt::Display for MemoryPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for MemoryPolicy {
    type Err = MemoryError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().replace('_', "-").as_str() {
            "when-full" | "whenfull" => Ok(MemoryPolicy::WhenFull),
            "always" => Ok(MemoryPolicy::Always),
            "never" => Ok(MemoryPolicy::Never),
            _ => Err(MemoryError::UnknownPolicy(s.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn when_full_follows_the_full_flag() {
        let mut q = MemoryQueue::new(3).unwrap();
        let p = MemoryPolicy::WhenFull;
        assert!(!p.include(&q));
        q.push(1);
        q.push(2);
        assert!(!p.include(&q));
        q.push(3);
        assert!(p.include(&q));
        q.push(4);
        assert!(p.include(&q));
    }

    #[test]
    fn always_and_never() {
        let mut q = MemoryQueue::new(3).unwrap();
        assert!(!MemoryPolicy::Always.include(&q));
        q.push(1);
        assert!(MemoryPolicy::Always.include(&q));
        assert!(!MemoryPolicy::Never.include(&q));
        q.push(2);
        q.push(3);
        assert!(!MemoryPolicy::Never.include(&q));
    }

    #[test]
    fn parse_display_and_serde() {
        for p in [
            MemoryPolicy::WhenFull,
            MemoryPolicy::Always,
            MemoryPolicy::Never,
        ] {
            assert_eq!(p.to_string().parse::<MemoryPolicy>().unwrap(), p);
            let json = serde_json::to_string(&p).unwrap();
            assert_eq!(json, format!("\"{}\"", p.as_str()));
            assert_eq!(serde_json::from_str::<MemoryPolicy>(&json).unwrap(), p);
        }
        assert_eq!(
            "When_Full".parse::<MemoryPolicy>().unwrap(),
            MemoryPolicy::WhenFull
        );
        let err = "sometimes".parse::<MemoryPolicy>().unwrap_err();
        assert_eq!(err, MemoryError::UnknownPolicy("sometimes".into()));
        assert!(err.to_string().contains("when-full"));
        assert_eq!(MemoryPolicy::default(), MemoryPolicy::WhenFull);
    }
}
