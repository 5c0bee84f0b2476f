//! [`MllmParser`]: the paper's Panoramic Scene Parsing with a multimodal chat model.
//!
//! Per view one Local Directional Parsing request (system + user text, the RGB image, the
//! dot-matrix image) and one Global Panoramic Summary request with all RGB images. All requests
//! of a step run concurrently, one thread each, so a step costs about one call's latency. An
//! unreadable answer gets one repair retry; after that the step fails with a typed error that
//! keeps the raw answers.

use super::{
    CallRecord, PanoramaInput, ParsedPanorama, ParserSource, SceneParseError, SceneParser,
};
use crate::answer::{GlobalSummary, LocalDescription};
use crate::ask::{ask, AskError};
use crate::dots::DotGrid;
use crate::model::ChatModel;
use crate::prompts::PromptSet;
use crate::requests::{global_request, local_request};

/// Scene parser over a [`ChatModel`].
pub struct MllmParser<M: ChatModel> {
    model: M,
    prompts: PromptSet,
    grid: DotGrid,
}

impl<M: ChatModel> MllmParser<M> {
    /// A parser with the built-in prompts and the 6x6 dot grid.
    pub fn new(model: M) -> Self {
        Self {
            model,
            prompts: PromptSet::builtin(),
            grid: DotGrid::default(),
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

    pub fn model(&self) -> &M {
        &self.model
    }

    pub fn prompts(&self) -> &PromptSet {
        &self.prompts
    }
}

type LocalResult = Result<(LocalDescription, Vec<CallRecord>), AskError>;
type GlobalResult = Result<(GlobalSummary, Vec<CallRecord>), AskError>;

impl<M: ChatModel> SceneParser for MllmParser<M> {
    fn name(&self) -> String {
        format!("mllm:{}", self.model.name())
    }

    fn parse(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        if input.views.is_empty() {
            return Err(SceneParseError::NoViews);
        }
        // Build every request first so that a prompt error costs no model call.
        let local_reqs = input
            .views
            .iter()
            .map(|v| local_request(&self.prompts, &input.target, v, self.grid))
            .collect::<Result<Vec<_>, _>>()?;
        let global_req = global_request(&self.prompts, &input.target, &input.views)?;

        let (local_results, global_result): (Vec<LocalResult>, GlobalResult) =
            std::thread::scope(|s| {
                let locals: Vec<_> = local_reqs
                    .iter()
                    .map(|req| {
                        s.spawn(move || {
                            ask::<LocalDescription, M>(&self.model, &self.prompts, req, |_| Ok(()))
                        })
                    })
                    .collect();
                let global = s.spawn(|| {
                    ask::<GlobalSummary, M>(&self.model, &self.prompts, &global_req, |_| Ok(()))
                });
                let locals = locals
                    .into_iter()
                    .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                    .collect();
                (
                    locals,
                    global
                        .join()
                        .unwrap_or_else(|p| std::panic::resume_unwind(p)),
                )
            });

        // Log every call (also of the failed ones) in view order, then the global one.
        let mut calls = Vec::new();
        let mut first_err: Option<AskError> = None;
        let mut locals = Vec::with_capacity(input.views.len());
        for (view, r) in input.views.iter().zip(local_results) {
            match r {
                Ok((mut l, c)) => {
                    l.direction = view.direction;
                    l.sanitise(self.grid);
                    calls.extend(c);
                    locals.push(l);
                }
                Err(e) => {
                    calls.extend(e.calls().iter().cloned());
                    first_err.get_or_insert(e);
                }
            }
        }
        let global = match global_result {
            Ok((g, c)) => {
                calls.extend(c);
                Some(g)
            }
            Err(e) => {
                calls.extend(e.calls().iter().cloned());
                first_err.get_or_insert(e);
                None
            }
        };
        if let Some(e) = first_err {
            let e = match e {
                AskError::Model {
                    purpose, source, ..
                } => AskError::Model {
                    purpose,
                    source,
                    calls: Vec::new(),
                },
                AskError::Answer {
                    purpose, source, ..
                } => AskError::Answer {
                    purpose,
                    source,
                    calls: Vec::new(),
                },
                p @ AskError::Prompt(_) => p,
            };
            return Err(SceneParseError::from_ask(e, calls));
        }
        Ok(ParsedPanorama {
            locals,
            global: global.expect("no error means the global summary is there"),
            source: ParserSource::Mllm {
                model: self.model.name(),
            },
            calls,
        })
    }
}
