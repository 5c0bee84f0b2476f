//! Ablation presets: the paper's Table 3 (3 vs 6 views, one-step vs decoupled, memory off vs
//! on) and the Deadlock Avoidance Test's memory comparison, as variants of one set of options.

use crate::setup::{Backends, RunOptions};
use panonav_memory::MemoryPolicy;
use panonav_sim::InvalidValue;

/// One configuration of an ablation.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub label: String,
    pub options: RunOptions,
    /// Why it cannot run with the given backends (shown in the table instead of numbers).
    pub unavailable: Option<String>,
}

/// A component an ablation takes out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ablation {
    /// 3 views (left, ahead, right) instead of 6.
    Views,
    /// One-step decisions from the images instead of parse-then-decide.
    Decoupling,
    /// No memory in the decision.
    Memory,
}

impl Ablation {
    /// Every preset, in the order of the paper's table.
    pub const ALL: [Ablation; 3] = [Ablation::Views, Ablation::Decoupling, Ablation::Memory];

    /// Its name on the command line and in Python.
    pub fn as_str(self) -> &'static str {
        match self {
            Ablation::Views => "views",
            Ablation::Decoupling => "decoupling",
            Ablation::Memory => "memory",
        }
    }
}

impl std::fmt::Display for Ablation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Ablation {
    type Err = InvalidValue;
    fn from_str(s: &str) -> Result<Self, InvalidValue> {
        Ablation::ALL
            .into_iter()
            .find(|a| a.as_str() == s.trim())
            .ok_or_else(|| {
                format!(
                    "unknown ablation '{}': use any of {}",
                    s.trim(),
                    Ablation::ALL.map(Ablation::as_str).join(", ")
                )
            })
            .map_err(InvalidValue)
    }
}

/// The variants of `ablations`: the full method first, then one variant per ablation with
/// that component taken out, as the rows of the paper's table.
pub fn variants(ablations: &[Ablation], base: &RunOptions, backends: &Backends) -> Vec<Variant> {
    let mut out = vec![Variant {
        label: "PanoNav (full)".into(),
        options: base.clone(),
        unavailable: None,
    }];
    for a in ablations {
        let mut o = base.clone();
        let (label, unavailable) = match a {
            Ablation::Views => {
                // captures only its three views: 8 turns per panorama instead of 12
                o.views = 3;
                ("3 views (forward)", None)
            }
            Ablation::Decoupling => {
                // the paper's one-step row: the MLLM decides from the images, no parser, no
                // memory (its prompt has none)
                o.one_step = true;
                o.memory_policy = MemoryPolicy::Never;
                (
                    "one-step decision",
                    backends.mllm.is_none().then(|| {
                        "needs a multimodal model (--mllm-url): the offline default has none"
                            .to_string()
                    }),
                )
            }
            Ablation::Memory => {
                o.memory_policy = MemoryPolicy::Never;
                ("w/o memory", None)
            }
        };
        out.push(Variant {
            label: label.into(),
            options: o,
            unavailable,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ablations_parse_by_name_and_name_the_choices_otherwise() {
        assert_eq!(" memory".parse::<Ablation>(), Ok(Ablation::Memory));
        let e = "colour".parse::<Ablation>().unwrap_err().0;
        assert_eq!(
            e,
            "unknown ablation 'colour': use any of views, decoupling, memory"
        );
        let v = variants(
            &[Ablation::Views, Ablation::Decoupling],
            &RunOptions::default(),
            &Backends::default(),
        );
        assert_eq!(v.len(), 3);
        assert_eq!(v[1].options.views, 3);
        assert!(v[2].unavailable.is_some(), "one-step needs an MLLM");
    }
}
