//! The decision `r_t`: which direction to take and whether the target is found.
//!
//! [`LlmDecider`] asks a language model with the paper's memory-guided prompt (repair retry,
//! then a logged fallback). [`HeuristicPlanner`] is the offline default: object–room
//! co-occurrence priors, openness, and a penalty for directions that look like remembered
//! places — deterministic, so that `panonav run` always works and is reproducible.

use crate::controller::FloorContext;
use panonav_memory::{MemoryPolicy, MemoryQueue};
use panonav_panorama::answer::{Decision, Distance, GlobalSummary, LocalDescription};
use panonav_panorama::ask::CallFailure;
use panonav_panorama::parser::{CallRecord, PanoramaInput, ParsedPanorama};
use panonav_panorama::prompts::PromptSet;
use panonav_panorama::{
    ask, categories::same_category, priors::co_occurrence, requests, ChatModel, DotGrid,
};
use std::sync::Arc;

/// What a decider produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DecisionOutcome {
    pub decision: Decision,
    /// Set when the model's answers were unusable (or there was nothing to decide from: no
    /// parse, no available view) and a safe fallback was taken instead.
    pub fallback: Option<String>,
    #[serde(skip)]
    pub calls: Vec<CallRecord>,
    /// Every failed attempt of the decision call (a model error, or an answer unreadable after
    /// its repair retry), re-asked ones included. Empty for a fallback without a model call.
    pub failures: Vec<CallFailure>,
    /// Whether the memory entered the decision input (the policy's verdict this step).
    pub used_memory: bool,
}

/// What the controller reports of the last decision's motion when it went nowhere (blocked,
/// or no progress over the last decisions): see [`crate::controller::ProgressMonitor`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DecisionFeedback {
    /// A sentence for the decision prompt ("the last move from here was blocked ...").
    pub text: String,
    /// The direction of this panorama that leads where the failed walk went.
    pub avoid: Option<u8>,
}

impl DecisionFeedback {
    /// The controller's report as the decision at `pose` over `views` (direction, clockwise
    /// angle) sees it.
    pub fn from_motion(
        f: crate::controller::MotionFeedback,
        pose: &crate::controller::Pose2,
        views: &[(u8, f32)],
    ) -> Self {
        Self {
            avoid: f.avoid_direction(pose, views),
            text: f.text,
        }
    }
}

/// Notes the controller's report on the newest memory entry (once), so that later decisions
/// see that place as a dead end.
pub fn note_on_memory(
    memory: &mut MemoryQueue<GlobalSummary>,
    f: &crate::controller::MotionFeedback,
) {
    if let Some(m) = memory.newest_mut() {
        if !m.description.contains(&f.text) {
            m.description = format!("{} (Note: {})", m.description.trim(), f.text);
        }
    }
}

/// Everything one decision is made from.
#[derive(Clone, Copy)]
pub struct DecisionInput<'a> {
    pub target: &'a str,
    pub input: &'a PanoramaInput,
    /// The parse (decoupled mode); `None` in one-step mode or when the parse failed.
    pub parsed: Option<&'a ParsedPanorama>,
    pub memory: &'a MemoryQueue<GlobalSummary>,
    pub policy: MemoryPolicy,
    pub feedback: Option<&'a DecisionFeedback>,
    /// The floor the decision is made on (what the agent knows of its height); the default
    /// (floor 0, nothing decided yet) where the caller does not follow floors.
    pub floor: FloorContext,
}

/// Chooses a direction from one step's parse and the memory.
pub trait Decider: Send + Sync {
    fn name(&self) -> String;
    fn decide(&self, d: &DecisionInput) -> DecisionOutcome;
}

/// Decoupled (the paper) or one-step (the MLLM decides from the images) decisions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecisionMode {
    Decoupled,
    OneStep,
}

/// The memory-guided decision by a (multimodal, for one-step) language model.
///
/// Decoupled mode asks the text model with the parse's available directions only (a view whose
/// local description failed is neither described nor allowed; a missing global summary is said
/// to be missing). Without a parse, or with no available view, the decision is the logged
/// fallback: a decoupled decider never sends the images (that is one-step mode, only when
/// asked for).
pub struct LlmDecider {
    pub model: Arc<dyn ChatModel>,
    pub prompts: PromptSet,
    pub mode: DecisionMode,
    pub grid: DotGrid,
    /// A failed decision call is asked again up to this many more times before the fallback
    /// (`--on-model-failure retry:N`; 0 otherwise).
    pub retries: u32,
}

impl Decider for LlmDecider {
    fn name(&self) -> String {
        format!("llm:{}", self.model.name())
    }
    fn decide(&self, d: &DecisionInput) -> DecisionOutcome {
        let DecisionInput {
            target,
            input,
            parsed,
            memory,
            policy,
            feedback,
            floor: _,
        } = *d;
        let all: Vec<u8> = input.views.iter().map(|v| v.direction).collect();
        let used_memory = policy.include(memory);
        // the controller's report of a dead end goes with the global summary
        let global = parsed
            .and_then(|p| p.global.as_ref())
            .map(|g| match feedback {
                Some(f) => GlobalSummary {
                    description: format!("{} (Note: {})", g.description.trim(), f.text),
                    ..g.clone()
                },
                None => g.clone(),
            });
        let (request, allowed) = match (self.mode, parsed) {
            (DecisionMode::OneStep, _) => (
                requests::onestep_request(
                    &self.prompts,
                    target,
                    &input.views,
                    self.grid,
                    memory,
                    policy,
                ),
                all,
            ),
            (DecisionMode::Decoupled, Some(p)) if !p.locals.is_empty() => (
                requests::decision_request(
                    &self.prompts,
                    target,
                    &p.locals,
                    global.as_ref(),
                    memory,
                    policy,
                ),
                p.available(),
            ),
            (DecisionMode::Decoupled, Some(_)) => {
                return fallback(
                    parsed,
                    &all,
                    "no local description is available (every view's model call failed)".into(),
                    vec![],
                    used_memory,
                )
            }
            (DecisionMode::Decoupled, None) => {
                return fallback(
                    None,
                    &all,
                    "the panorama has no parse (the decoupled decision needs one)".into(),
                    vec![],
                    used_memory,
                )
            }
        };
        let request = match request {
            Ok(r) => r,
            Err(e) => {
                return fallback(
                    parsed,
                    &allowed,
                    format!("the decision prompt could not be built: {e}"),
                    vec![],
                    used_memory,
                )
            }
        };
        let asked = ask::ask_retrying::<Decision, _>(
            &*self.model,
            &self.prompts,
            &request,
            |d: &Decision| d.validate(&allowed),
            self.retries,
        );
        match asked.answer {
            Ok(decision) => DecisionOutcome {
                decision,
                fallback: None,
                calls: asked.calls,
                failures: asked.failures,
                used_memory,
            },
            Err(e) => {
                let mut out = fallback(
                    parsed,
                    &allowed,
                    panonav_sim::format_chain(&e),
                    asked.calls,
                    used_memory,
                );
                out.failures = asked.failures;
                out
            }
        }
    }
}

/// The safe fallback: the most informative explorable available direction of the parse (else
/// straight ahead, else the first allowed direction), never "found".
pub(crate) fn fallback(
    parsed: Option<&ParsedPanorama>,
    allowed: &[u8],
    why: String,
    calls: Vec<CallRecord>,
    used_memory: bool,
) -> DecisionOutcome {
    let direction = parsed
        .and_then(|p| {
            p.locals
                .iter()
                .filter(|l| l.explorable && allowed.contains(&l.direction))
                .max_by(|a, b| {
                    a.information_richness
                        .partial_cmp(&b.information_richness)
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
                .map(|l| l.direction)
        })
        .unwrap_or_else(|| {
            if allowed.contains(&1) || allowed.is_empty() {
                1
            } else {
                allowed[0]
            }
        });
    DecisionOutcome {
        decision: Decision {
            direction,
            found: false,
            reason: format!("fallback: {why}"),
        },
        fallback: Some(why),
        calls,
        failures: Vec::new(),
        used_memory,
    }
}

/// The offline planner.
#[derive(Debug, Clone)]
pub struct HeuristicPlanner {
    /// Weight of the memory penalty for a direction resembling remembered places.
    pub memory_weight: f32,
    /// Penalty for direction 4 (straight back, where the last move came from).
    pub backtrack_penalty: f32,
    /// Penalty for the direction the controller reports as a dead end.
    pub dead_end_penalty: f32,
}

impl Default for HeuristicPlanner {
    fn default() -> Self {
        Self {
            memory_weight: 0.6,
            backtrack_penalty: 0.8,
            dead_end_penalty: 2.5,
        }
    }
}

/// The remembered summaries made on `floor` (or on no known floor): a place remembered on
/// another floor does not resemble this floor's (a bedroom upstairs is not the one downstairs).
fn on_floor<'a>(
    memory: impl Iterator<Item = &'a GlobalSummary>,
    floor: FloorContext,
) -> Vec<&'a GlobalSummary> {
    memory
        .filter(|g| g.floor.is_none_or(|f| f == floor.floor))
        .collect()
}

/// How much a direction's description resembles a remembered summary: shared room type and
/// the Jaccard overlap of object names.
fn resemblance(local: &LocalDescription, remembered: &GlobalSummary) -> f32 {
    let room = if !local.room_type.is_empty()
        && local.room_type != "unknown"
        && local.room_type == remembered.room_type
    {
        0.5
    } else {
        0.0
    };
    let a: Vec<&str> = local.objects.iter().map(|o| o.name.as_str()).collect();
    let b: Vec<&str> = remembered.objects.iter().map(|s| s.as_str()).collect();
    if a.is_empty() || b.is_empty() {
        return room;
    }
    let inter = a
        .iter()
        .filter(|x| b.iter().any(|y| same_category(x, y)))
        .count() as f32;
    let union = (a.len() + b.len()) as f32 - inter;
    room + 0.5 * inter / union.max(1.0)
}

impl HeuristicPlanner {
    /// Score of one direction (higher is better) and whether the target is in it, near enough.
    pub fn score(
        &self,
        target: &str,
        local: &LocalDescription,
        memory: &[&GlobalSummary],
    ) -> (f32, bool) {
        let sees_target = local
            .objects
            .iter()
            .find(|o| same_category(&o.name, target));
        if let Some(o) = sees_target {
            let found = matches!(o.distance, Some(Distance::Near) | Some(Distance::Mid));
            // seen but the way is blocked right ahead: still promising, not a sure thing
            let base = if local.explorable || found { 10.0 } else { 3.0 };
            return (base + if found { 1.0 } else { 0.0 }, found);
        }
        let prior = local
            .objects
            .iter()
            .map(|o| co_occurrence(target, &o.name))
            .fold(co_occurrence(target, &local.room_type), f32::max);
        let open = if local.explorable { 1.0 } else { -2.0 };
        let penalty = memory
            .iter()
            .map(|m| resemblance(local, m))
            .fold(0.0, f32::max);
        (
            1.5 * prior + 0.8 * local.target_likelihood + 0.6 * local.information_richness + open
                - self.memory_weight * penalty,
            false,
        )
    }
}

impl Decider for HeuristicPlanner {
    fn name(&self) -> String {
        "heuristic (co-occurrence priors, openness, memory penalty)".into()
    }
    fn decide(&self, d: &DecisionInput) -> DecisionOutcome {
        let DecisionInput {
            target,
            input,
            parsed,
            memory,
            policy,
            feedback,
            floor,
        } = *d;
        let all: Vec<u8> = input.views.iter().map(|v| v.direction).collect();
        let used_memory = policy.include(memory);
        let avoid = feedback.and_then(|f| f.avoid);
        let Some(parsed) = parsed else {
            return fallback(
                None,
                &all,
                "the heuristic planner needs a parsed panorama (decoupled mode)".into(),
                vec![],
                used_memory,
            );
        };

        let remembered: Vec<&GlobalSummary> = if used_memory {
            on_floor(memory.iter(), floor)
        } else {
            vec![]
        };
        let mut best: Option<(f32, &LocalDescription, bool)> = None;
        let mut table = Vec::new();
        for l in &parsed.locals {
            let (mut s, found) = self.score(target, l, &remembered);
            // going straight back where the last move came from undoes it: discourage it
            if l.direction == 4 && input.views.len() == 6 {
                s -= self.backtrack_penalty;
            }
            // the controller found that way blocked (the target in view is still worth it)
            if avoid == Some(l.direction) && !found {
                s -= self.dead_end_penalty;
            }

            table.push(format!("{}:{s:.2}", l.direction));
            // ties go to the smaller turn (direction 1, then 2/6, ...)
            let turn = (l.direction as f32 - 1.0).min(7.0 - l.direction as f32);
            let s = s - 0.01 * turn;
            if best.is_none_or(|(b, _, _)| s > b) {
                best = Some((s, l, found));
            }
        }
        let Some((score, l, found)) = best else {
            return fallback(
                Some(parsed),
                &all,
                "no local description is available (every view's model call failed)".into(),
                vec![],
                used_memory,
            );
        };
        DecisionOutcome {
            decision: Decision {
                direction: l.direction,
                found,
                reason: format!(
                    "scores [{}]; chose {} (score {score:.2}): room {}, objects [{}], explorable {}{}",
                    table.join(" "),
                    l.direction,
                    l.room_type,
                    l.objects
                        .iter()
                        .map(|o| o.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                    l.explorable,
                    if found {
                        format!("; {target} in view")
                    } else {
                        String::new()
                    }
                ),
            },
            fallback: None,
            calls: vec![],
            failures: Vec::new(),
            used_memory,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn places_remembered_on_another_floor_are_not_this_floors() {
        let room = |floor| GlobalSummary {
            objects: vec!["nightstand".into()],
            room_type: "bedroom".into(),
            description: "a bedroom".into(),
            floor,
        };
        let memory = [room(Some(0)), room(Some(1)), room(None)];
        let here = |floor| on_floor(memory.iter(), FloorContext { floor });
        assert_eq!(here(1), vec![&memory[1], &memory[2]]);
        assert_eq!(here(0), vec![&memory[0], &memory[2]]);
        // the memory as a model reads it says the floor when it is not the start's
        assert_eq!(
            memory[1].to_string(),
            "a bedroom (floor +1; room: bedroom; objects: nightstand)"
        );
        assert_eq!(
            memory[0].to_string(),
            "a bedroom (room: bedroom; objects: nightstand)"
        );
    }
}
