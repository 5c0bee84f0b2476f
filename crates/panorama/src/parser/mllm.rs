//! [`MllmParser`]: the paper's Panoramic Scene Parsing with a multimodal chat model.
//!
//! Per view one Local Directional Parsing request (system + user text, the RGB image, the
//! dot-matrix image) and one Global Panoramic Summary request with all RGB images. All requests
//! of a step run concurrently, one thread each, so a step costs about one call's latency. An
//! unreadable answer gets one repair retry, and a failed call is asked again up to
//! [`MllmParser::with_retries`] times; after that its part is missing from the parse (the
//! view in `unavailable`, or no global summary), the failure recorded in `failures`, and the
//! step goes on with the rest. Only a cancelled call ends the parse with an error.

use super::{PanoramaInput, ParsedPanorama, ParserSource, SceneParseError, SceneParser};
use crate::answer::{GlobalSummary, LocalDescription};
use crate::ask::{ask_retrying, AskError, Asked};
use crate::dots::DotGrid;
use crate::model::ChatModel;
use crate::prompts::PromptSet;
use crate::requests::{global_request, local_request};

/// Scene parser over a [`ChatModel`].
pub struct MllmParser<M: ChatModel> {
    model: M,
    prompts: PromptSet,
    grid: DotGrid,
    retries: u32,
}

impl<M: ChatModel> MllmParser<M> {
    /// A parser with the built-in prompts and the 6x6 dot grid.
    pub fn new(model: M) -> Self {
        Self {
            model,
            prompts: PromptSet::builtin(),
            grid: DotGrid::default(),
            retries: 0,
        }
    }

    pub fn with_prompts(mut self, prompts: PromptSet) -> Self {
        self.prompts = prompts;
        self
    }

    /// The grid the dot-matrix images were drawn with (stated in the prompt; dots in answers
    /// are clamped onto it).
    pub fn with_grid(mut self, grid: DotGrid) -> Self {
        self.grid = grid;
        self
    }

    /// Asks a failed call (a model error, or an answer unreadable after its repair retry)
    /// again up to `retries` more times before its part is unavailable (`--on-model-failure
    /// retry:N`). 0 (the default) gives up at once.
    pub fn with_retries(mut self, retries: u32) -> Self {
        self.retries = retries;
        self
    }

    pub fn model(&self) -> &M {
        &self.model
    }

    pub fn prompts(&self) -> &PromptSet {
        &self.prompts
    }
}

type LocalResult = Asked<LocalDescription>;
type GlobalResult = Asked<GlobalSummary>;

impl<M: ChatModel> SceneParser for MllmParser<M> {
    fn name(&self) -> String {
        format!("mllm:{}", self.model.name())
    }

    fn parse(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        self.parse_with(input, true)
    }

    /// One model call per view, without the global summary's.
    fn parse_view(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        self.parse_with(input, false)
    }
}

impl<M: ChatModel> MllmParser<M> {
    /// The views' local descriptions in parallel and, with `global`, the global summary.
    fn parse_with(
        &self,
        input: &PanoramaInput,
        global: bool,
    ) -> Result<ParsedPanorama, SceneParseError> {
        if input.views.is_empty() {
            return Err(SceneParseError::NoViews);
        }
        // Build every request first so that a prompt error costs no model call.
        let local_reqs = input
            .views
            .iter()
            .map(|v| local_request(&self.prompts, &input.target, v, self.grid))
            .collect::<Result<Vec<_>, _>>()?;
        let global_req = global
            .then(|| global_request(&self.prompts, &input.target, &input.views))
            .transpose()?;
        let retries = self.retries;

        let (local_results, global_result): (Vec<LocalResult>, Option<GlobalResult>) =
            std::thread::scope(|s| {
                let locals: Vec<_> = local_reqs
                    .iter()
                    .map(|req| {
                        s.spawn(move || {
                            ask_retrying::<LocalDescription, M>(
                                &self.model,
                                &self.prompts,
                                req,
                                |_| Ok(()),
                                retries,
                            )
                        })
                    })
                    .collect();
                let global = global_req.as_ref().map(|req| {
                    s.spawn(move || {
                        ask_retrying::<GlobalSummary, M>(
                            &self.model,
                            &self.prompts,
                            req,
                            |_| Ok(()),
                            retries,
                        )
                    })
                });
                let locals = locals
                    .into_iter()
                    .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                    .collect();
                (
                    locals,
                    global.map(|g| g.join().unwrap_or_else(|p| std::panic::resume_unwind(p))),
                )
            });

        // Log every call (also of the failed ones) in view order, then the global one. A
        // failed part is left out (its view unavailable, or no global summary); a cancelled
        // call ends the parse with its error (a stop, not a model failure).
        let mut calls = Vec::new();
        let mut failures = Vec::new();
        let mut interrupted: Option<AskError> = None;
        let mut locals = Vec::with_capacity(input.views.len());
        let mut unavailable = Vec::new();
        for (view, r) in input.views.iter().zip(local_results) {
            calls.extend(r.calls);
            failures.extend(r.failures);
            match r.answer {
                Ok(mut l) => {
                    l.direction = view.direction;
                    l.sanitise(self.grid);
                    locals.push(l);
                }
                Err(e) => {
                    if e.is_interrupted() {
                        interrupted.get_or_insert(e);
                    }
                    unavailable.push(view.direction);
                }
            }
        }
        let mut global = None;
        if let Some(r) = global_result {
            calls.extend(r.calls);
            failures.extend(r.failures);
            match r.answer {
                Ok(g) => global = Some(g),
                Err(e) => {
                    if e.is_interrupted() {
                        interrupted.get_or_insert(e);
                    }
                }
            }
        }
        if let Some(e) = interrupted {
            return Err(SceneParseError::from_ask(e, calls));
        }
        Ok(ParsedPanorama {
            locals,
            global,
            unavailable,
            source: ParserSource::Mllm {
                model: self.model.name(),
            },
            calls,
            failures,
        })
    }
}
