//! Builders of every [`ChatRequest`] the pipeline sends: local parsing, global summary,
//! decision (text only, with memory when the policy says so), one-step decision (images) and
//! repair. Each states the answer's JSON Schema in the prompt and as `response_schema`.

use crate::answer::{Decision, GlobalSummary, LocalDescription};
use crate::direction::Direction;
use crate::dots::DotGrid;
use crate::model::{ChatRequest, Message, Part, ResponseSchema, Role};
use crate::parser::ViewInput;
use crate::prompts::{PromptError, PromptKind, PromptSet, RenderedPrompt};
use panonav_memory::{MemoryPolicy, MemoryQueue};
use serde_json::Value;
use std::fmt::Display;

fn schema_text(schema: &Value) -> String {
    serde_json::to_string_pretty(schema).unwrap_or_else(|_| schema.to_string())
}

fn messages(p: RenderedPrompt, extra: Vec<Part>) -> Vec<Message> {
    let mut user = Message::user(p.user);
    user.parts.extend(extra);
    vec![Message::system(p.system), user]
}

/// The decision schema with `direction` limited to the offered directions.
pub fn decision_schema(allowed: &[u8]) -> Value {
    let mut s = Decision::json_schema();
    if !allowed.is_empty() {
        s["properties"]["direction"] = serde_json::json!({
            "type": "integer",
            "enum": allowed,
            "description": "number of the direction to go"
        });
    }
    s
}

/// Local Directional Parsing of one view: system + user text, then the RGB image and the
/// dot-matrix image, in that order. Purpose `"local:<direction>"`.
pub fn local_request(
    prompts: &PromptSet,
    target: &str,
    view: &ViewInput,
    grid: DotGrid,
) -> Result<ChatRequest, PromptError> {
    let schema = LocalDescription::json_schema();
    let (dir, label, angle) = (
        view.direction.to_string(),
        view.label(),
        format!("{:.0}", view.angle_deg),
    );
    let (grid_s, rows, cols) = (
        grid.to_string(),
        grid.rows.to_string(),
        grid.cols.to_string(),
    );
    let st = schema_text(&schema);
    let p = prompts.render(
        PromptKind::Local,
        &[
            ("target", target),
            ("schema", &st),
            ("direction", &dir),
            ("direction_label", &label),
            ("angle", &angle),
            ("grid", &grid_s),
            ("grid_rows", &rows),
            ("grid_cols", &cols),
        ],
    )?;
    Ok(ChatRequest {
        messages: messages(
            p,
            vec![
                Part::Image(view.rgb.clone()),
                Part::Image(view.dots.clone()),
            ],
        ),
        response_schema: Some(ResponseSchema {
            name: "local_description".into(),
            schema,
        }),
        purpose: format!("local:{}", view.direction),
    })
}

/// Global Panoramic Summary: the text, then each view's label and RGB image. Purpose "global".
pub fn global_request(
    prompts: &PromptSet,
    target: &str,
    views: &[ViewInput],
) -> Result<ChatRequest, PromptError> {
    let schema = GlobalSummary::json_schema();
    let st = schema_text(&schema);
    let list = views
        .iter()
        .map(|v| v.label())
        .collect::<Vec<_>>()
        .join(", ");
    let n = views.len().to_string();
    let p = prompts.render(
        PromptKind::Global,
        &[
            ("schema", &st),
            ("target", target),
            ("n_views", &n),
            ("view_list", &list),
        ],
    )?;
    let mut extra = Vec::new();
    for v in views {
        extra.push(Part::Text(format!("{}:", capitalise(&v.label()))));
        extra.push(Part::Image(v.rgb.clone()));
    }
    Ok(ChatRequest {
        messages: messages(p, extra),
        response_schema: Some(ResponseSchema {
            name: "global_summary".into(),
            schema,
        }),
        purpose: "global".into(),
    })
}

/// The memory block for `{memory}`: empty unless `policy.include(memory)`.
pub fn memory_block<T: Display>(
    prompts: &PromptSet,
    memory: &MemoryQueue<T>,
    policy: MemoryPolicy,
) -> Result<String, PromptError> {
    if !policy.include(memory) {
        return Ok(String::new());
    }
    let entries = memory
        .iter()
        .enumerate()
        .map(|(i, e)| format!("{}. {e}", i + 1))
        .collect::<Vec<_>>()
        .join("\n");
    let (n, cap) = (memory.len().to_string(), memory.capacity().to_string());
    Ok(prompts
        .render(
            PromptKind::Memory,
            &[("entries", &entries), ("n", &n), ("capacity", &cap)],
        )?
        .user
        + "\n")
}

fn label_of(direction: u8) -> String {
    Direction::new(direction)
        .map(|d| d.label())
        .unwrap_or_else(|_| format!("direction {direction}"))
}

/// What `{global_summary}` says when the step has no global summary (its model call failed).
pub const NO_GLOBAL_SUMMARY: &str = "No summary of the current place is available (the model call that makes it failed); decide from the descriptions of the directions above.";

/// The decision `r_t = F(ld_t, gs_t[, Q_t])` as a text-only request. The memory entries are in
/// the prompt exactly when `policy.include(memory)`. Only the directions of `locals` are listed
/// and allowed (a view whose description failed is left out); without a global summary the
/// prompt says so ([`NO_GLOBAL_SUMMARY`]). Purpose "decision".
pub fn decision_request<T: Display>(
    prompts: &PromptSet,
    target: &str,
    locals: &[LocalDescription],
    global: Option<&GlobalSummary>,
    memory: &MemoryQueue<T>,
    policy: MemoryPolicy,
) -> Result<ChatRequest, PromptError> {
    let allowed: Vec<u8> = locals.iter().map(|l| l.direction).collect();
    let schema = decision_schema(&allowed);
    let st = schema_text(&schema);
    let directions = allowed
        .iter()
        .map(|&d| label_of(d))
        .collect::<Vec<_>>()
        .join(", ");
    let local_text = locals
        .iter()
        .map(|l| format!("- {}", l.describe()))
        .collect::<Vec<_>>()
        .join("\n");
    let mem = memory_block(prompts, memory, policy)?;
    let n = locals.len().to_string();
    let g = global.map_or_else(|| NO_GLOBAL_SUMMARY.to_string(), |g| g.to_string());
    let p = prompts.render(
        PromptKind::Decision,
        &[
            ("target", target),
            ("local_descriptions", &local_text),
            ("global_summary", &g),
            ("memory", &mem),
            ("schema", &st),
            ("directions", &directions),
            ("n_views", &n),
        ],
    )?;
    Ok(ChatRequest {
        messages: messages(p, Vec::new()),
        response_schema: Some(ResponseSchema {
            name: "decision".into(),
            schema,
        }),
        purpose: "decision".into(),
    })
}

/// The one-step ablation: the model decides straight from the images (per view its label, the
/// RGB image and the dot-matrix image), with the same answer schema. Purpose "onestep".
pub fn onestep_request<T: Display>(
    prompts: &PromptSet,
    target: &str,
    views: &[ViewInput],
    grid: DotGrid,
    memory: &MemoryQueue<T>,
    policy: MemoryPolicy,
) -> Result<ChatRequest, PromptError> {
    let allowed: Vec<u8> = views.iter().map(|v| v.direction).collect();
    let schema = decision_schema(&allowed);
    let st = schema_text(&schema);
    let directions = views
        .iter()
        .map(|v| v.label())
        .collect::<Vec<_>>()
        .join(", ");
    let mem = memory_block(prompts, memory, policy)?;
    let (n, g) = (views.len().to_string(), grid.to_string());
    let p = prompts.render(
        PromptKind::OneStep,
        &[
            ("target", target),
            ("schema", &st),
            ("directions", &directions),
            ("n_views", &n),
            ("grid", &g),
            ("memory", &mem),
        ],
    )?;
    let mut extra = Vec::new();
    for v in views {
        extra.push(Part::Text(format!("{}:", capitalise(&v.label()))));
        extra.push(Part::Image(v.rgb.clone()));
        extra.push(Part::Image(v.dots.clone()));
    }
    Ok(ChatRequest {
        messages: messages(p, extra),
        response_schema: Some(ResponseSchema {
            name: "decision".into(),
            schema,
        }),
        purpose: "onestep".into(),
    })
}

/// The repair request: shows the unreadable answer, the problem and the schema, asks for the
/// corrected JSON only. Text only; `purpose` is that of the call being repaired.
pub fn repair_request(
    prompts: &PromptSet,
    purpose: &str,
    expected: &str,
    schema: &Value,
    raw_answer: &str,
    error: &str,
) -> Result<ChatRequest, PromptError> {
    let st = schema_text(schema);
    let p = prompts.render(
        PromptKind::Repair,
        &[
            ("raw_answer", raw_answer),
            ("error", error),
            ("schema", &st),
            ("expected", expected),
        ],
    )?;
    Ok(ChatRequest {
        messages: vec![
            Message {
                role: Role::System,
                parts: vec![Part::Text(p.system)],
            },
            Message::user(p.user),
        ],
        response_schema: Some(ResponseSchema {
            name: snake(expected),
            schema: schema.clone(),
        }),
        purpose: purpose.to_string(),
    })
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

/// "LocalDescription" -> "local_description".
fn snake(s: &str) -> String {
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.extend(c.to_lowercase());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::RgbImage;
    use std::sync::Arc;

    fn view(direction: u8) -> ViewInput {
        ViewInput {
            direction,
            angle_deg: (direction - 1) as f32 * 60.0,
            rgb: Arc::new(RgbImage::new(2, 2)),
            dots: Arc::new(RgbImage::new(2, 2)),
            ground_truth: None,
        }
    }

    fn no_leftover_placeholders(text: &str) {
        for kind in PromptKind::ALL {
            for p in kind.placeholders().0 {
                assert!(
                    !text.contains(&format!("{{{p}}}")),
                    "unrendered {{{p}}} in:\n{text}"
                );
            }
        }
    }

    #[test]
    fn local_prompt_asks_for_everything_the_paper_parses() {
        let req = local_request(
            &PromptSet::builtin(),
            "potted plant",
            &view(6),
            DotGrid { rows: 4, cols: 5 },
        )
        .unwrap();
        let sys = req.messages[0].text();
        let user = req.messages[1].text();
        no_leftover_placeholders(&sys);
        no_leftover_placeholders(&user);
        for needle in [
            "potted plant",
            "direction 6 (60° left)",
            "4 rows x 5 columns",
            "(row,col)",
            "Row 1 is at the top",
            "nearest",
            "\"near\"",
            "\"mid\"",
            "\"far\"",
            "relations",
            "room_type",
            "target_likelihood",
            "information_richness",
            "explorable",
            "Set \"direction\" to 6",
        ] {
            assert!(user.contains(needle), "missing {needle:?} in:\n{user}");
        }
        assert!(user.contains(&schema_text(&LocalDescription::json_schema())));
        assert_eq!(req.purpose, "local:6");
    }

    #[test]
    fn global_and_repair_prompts_render_fully() {
        let views: Vec<_> = (1..=6).map(view).collect();
        let g = global_request(&PromptSet::builtin(), "bed", &views).unwrap();
        let text = g.messages[1].text();
        no_leftover_placeholders(&text);
        assert!(text.contains("bed") && text.contains("description") && text.contains("room_type"));
        assert!(text.contains("Direction 4 (180° behind):"));
        let r = repair_request(
            &PromptSet::builtin(),
            "local:2",
            "LocalDescription",
            &LocalDescription::json_schema(),
            "RAW {x}",
            "no JSON",
        )
        .unwrap();
        let text = r.messages[1].text();
        no_leftover_placeholders(&text);
        assert!(
            text.contains("RAW {x}")
                && text.contains("no JSON")
                && text.contains("LocalDescription")
        );
        assert_eq!(r.purpose, "local:2");
        assert_eq!(r.response_schema.unwrap().name, "local_description");
    }
}
