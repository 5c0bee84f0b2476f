//! Ablation presets: the paper's Table 3 (3 vs 6 views, one-step vs decoupled, memory off vs
//! on) and the Deadlock Avoidance Test's memory comparison, as variants of one set of options.

use crate::setup::{Backends, RunOptions};
use panonav_memory::MemoryPolicy;

/// One configuration of an ablation.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub label: String,
    pub options: RunOptions,
    /// Why it cannot run with the given backends (shown in the table instead of numbers).
    pub unavailable: Option<String>,
}

/// The components an ablation can take out.
pub const ABLATIONS: &[&str] = &["views", "decoupling", "memory"];

/// The variants of `ablations` (a subset of [`ABLATIONS`]): the full method first, then one
/// variant per ablation with that component taken out, as the rows of the paper's table.
pub fn variants(
    ablations: &[String],
    base: &RunOptions,
    backends: &Backends,
) -> Result<Vec<Variant>, String> {
    let mut out = vec![Variant {
        label: "PanoNav (full)".into(),
        options: base.clone(),
        unavailable: None,
    }];
    for a in ablations {
        let mut o = base.clone();
        let (label, unavailable) = match a.trim() {
            "views" => {
                // captures only its three views: 8 turns per panorama instead of 12
                o.views = 3;
                ("3 views (forward)".to_string(), None)
            }
            "decoupling" => {
                // the paper's one-step row: the MLLM decides from the images, no parser, no
                // memory (its prompt has none)
                o.one_step = true;
                o.memory_policy = MemoryPolicy::Never;
                (
                    "one-step decision".to_string(),
                    backends.mllm.is_none().then(|| {
                        "needs a multimodal model (--mllm-url): the offline default has none"
                            .to_string()
                    }),
                )
            }
            "memory" => {
                o.memory_policy = MemoryPolicy::Never;
                ("w/o memory".to_string(), None)
            }
            other => {
                return Err(format!(
                    "unknown ablation '{other}': use any of {}",
                    ABLATIONS.join(", ")
                ))
            }
        };
        out.push(Variant {
            label,
            options: o,
            unavailable,
        });
    }
    Ok(out)
}
