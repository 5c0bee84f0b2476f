//! The MLLM scene parser against a scripted fake chat model: request contents, concurrency,
//! repair retry and typed failures.

use image::{Rgb, RgbImage};
use panonav_panorama::{
    draw_dot_matrix, ChatModel, ChatRequest, ChatResponse, Direction, DotGrid, FailureKind,
    MllmParser, ModelError, PanoramaInput, ParserSource, Part, SceneParseError, SceneParser,
    ViewInput,
};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

type Responder = dyn Fn(&ChatRequest, usize) -> Result<String, ModelError> + Send + Sync;

struct FakeModel {
    delay: Duration,
    respond: Box<Responder>,
    log: Mutex<Vec<ChatRequest>>,
    active: AtomicUsize,
    max_active: AtomicUsize,
}

impl FakeModel {
    fn new(
        delay_ms: u64,
        respond: impl Fn(&ChatRequest, usize) -> Result<String, ModelError> + Send + Sync + 'static,
    ) -> Self {
        Self {
            delay: Duration::from_millis(delay_ms),
            respond: Box::new(respond),
            log: Mutex::new(Vec::new()),
            active: AtomicUsize::new(0),
            max_active: AtomicUsize::new(0),
        }
    }
    fn requests(&self) -> Vec<ChatRequest> {
        self.log.lock().unwrap().clone()
    }
}

impl ChatModel for FakeModel {
    fn name(&self) -> String {
        "fake".into()
    }
    fn chat(&self, request: &ChatRequest) -> Result<ChatResponse, ModelError> {
        let now = self.active.fetch_add(1, Ordering::SeqCst) + 1;
        self.max_active.fetch_max(now, Ordering::SeqCst);
        let nth = {
            let mut log = self.log.lock().unwrap();
            let nth = log.iter().filter(|r| r.purpose == request.purpose).count();
            log.push(request.clone());
            nth
        };
        std::thread::sleep(self.delay);
        self.active.fetch_sub(1, Ordering::SeqCst);
        let text = (self.respond)(request, nth)?;
        Ok(ChatResponse {
            text,
            prompt_tokens: Some(100),
            completion_tokens: Some(20),
            seconds: self.delay.as_secs_f64(),
        })
    }
}

fn local_answer(direction: &str) -> String {
    let visible = direction == "local:2";
    format!(
        r#"{{"direction": 1, "objects": [{{"name": "{}", "dot": [9, 0], "distance": "near"}}], "relations": [], "room_type": "living room", "target_likelihood": {}, "information_richness": 0.5, "explorable": true}}"#,
        if visible { "sofa" } else { "lamp" },
        if visible { 1.0 } else { 0.2 }
    )
}

const GLOBAL: &str = r#"{"objects": ["sofa", "lamp"], "room_type": "living room", "description": "living room with a sofa"}"#;

fn scripted(req: &ChatRequest, _nth: usize) -> Result<String, ModelError> {
    Ok(if req.purpose == "global" {
        GLOBAL.to_string()
    } else {
        local_answer(&req.purpose)
    })
}

fn panorama() -> PanoramaInput {
    let views = Direction::all()
        .map(|d| {
            let v = d.index();
            let rgb = Arc::new(RgbImage::from_pixel(64, 48, Rgb([v * 40, 100, 200])));
            let dots = Arc::new(draw_dot_matrix(&rgb, DotGrid::default()));
            ViewInput {
                direction: v,
                angle_deg: d.angle_deg_clockwise(),
                rgb,
                dots,
                ground_truth: None,
            }
        })
        .collect();
    PanoramaInput {
        views,
        target: "sofa".into(),
    }
}

#[test]
fn seven_concurrent_calls_cost_about_one() {
    let model = Arc::new(FakeModel::new(200, scripted));
    let parser = MllmParser::new(model.clone());
    let t0 = Instant::now();
    let out = parser.parse(&panorama()).unwrap();
    let elapsed = t0.elapsed();
    assert!(
        elapsed < Duration::from_millis(400),
        "took {elapsed:?}, less than two calls' worth expected"
    );
    assert_eq!(
        model.max_active.load(Ordering::SeqCst),
        7,
        "6 local + 1 global requests at once"
    );
    assert_eq!(model.requests().len(), 7);
    assert_eq!(out.calls.len(), 7);
    assert_eq!(
        out.source,
        ParserSource::Mllm {
            model: "fake".into()
        }
    );
    assert_eq!(parser.name(), "mllm:fake");
}

#[test]
fn requests_carry_images_schema_target_and_angle() {
    let model = Arc::new(FakeModel::new(0, scripted));
    let input = panorama();
    MllmParser::new(model.clone()).parse(&input).unwrap();
    let reqs = model.requests();
    for view in &input.views {
        let purpose = format!("local:{}", view.direction);
        let req = reqs
            .iter()
            .find(|r| r.purpose == purpose)
            .unwrap_or_else(|| panic!("no {purpose} request"));
        assert_eq!(req.messages.len(), 2);
        assert_eq!(req.messages[0].role, panonav_panorama::Role::System);
        let user = &req.messages[1];
        let images: Vec<_> = user.images().collect();
        assert_eq!(images.len(), 2, "{purpose}: RGB and dot image");
        assert!(Arc::ptr_eq(images[0], &view.rgb), "{purpose}: RGB first");
        assert!(
            Arc::ptr_eq(images[1], &view.dots),
            "{purpose}: dot matrix second"
        );
        assert!(
            matches!(user.parts[0], Part::Text(_)),
            "text before the images"
        );
        let text = user.text();
        assert!(text.contains("sofa"), "{purpose}: target");
        let label = Direction::new(view.direction).unwrap().label();
        assert!(text.contains(&label), "{purpose}: {label}");
        assert!(
            text.contains("\"target_likelihood\""),
            "{purpose}: schema in the prompt"
        );
        assert!(
            text.contains("(row,col)") && text.contains("Row 1 is at the top"),
            "{purpose}: dot explanation"
        );
        let schema = req.response_schema.as_ref().expect("response schema");
        assert_eq!(schema.name, "local_description");
        assert_eq!(
            schema.schema,
            panonav_panorama::LocalDescription::json_schema()
        );
    }
    let global = reqs.iter().find(|r| r.purpose == "global").unwrap();
    assert_eq!(global.messages[1].images().count(), 6);
    assert!(global.messages[1].text().contains("direction 6 (60° left)"));
    assert_eq!(
        global.response_schema.as_ref().unwrap().schema,
        panonav_panorama::GlobalSummary::json_schema()
    );
}

#[test]
fn locals_take_the_view_direction_and_dots_are_clamped() {
    let model = Arc::new(FakeModel::new(0, scripted));
    let out = MllmParser::new(model).parse(&panorama()).unwrap();
    assert_eq!(
        out.locals.iter().map(|l| l.direction).collect::<Vec<_>>(),
        vec![1, 2, 3, 4, 5, 6]
    );
    assert_eq!(out.locals[1].objects[0].name, "sofa");
    assert_eq!(out.locals[1].target_likelihood, 1.0);
    assert_eq!(
        out.locals[0].objects[0].dot,
        Some((6, 1).into()),
        "dot (9,0) clamped onto the 6x6 grid"
    );
    assert_eq!(out.global.as_ref().unwrap().room_type, "living room");
    assert!(!out.is_partial() && out.unavailable.is_empty() && out.failures.is_empty());
    // Calls in view order, then the global one.
    let purposes: Vec<_> = out.calls.iter().map(|c| c.purpose.as_str()).collect();
    assert_eq!(
        purposes,
        vec!["local:1", "local:2", "local:3", "local:4", "local:5", "local:6", "global"]
    );
    assert!(out
        .calls
        .iter()
        .all(|c| !c.repaired && c.error.is_none() && c.prompt_tokens == Some(100)));
    assert!(out.calls[0].prompt.contains("<image 64x48>"));
}

#[test]
fn one_repair_retry_fixes_a_bad_answer() {
    let model = Arc::new(FakeModel::new(0, |req: &ChatRequest, nth| {
        if req.purpose == "local:3" && nth == 0 {
            Ok("Sorry, I can only see a wall here.".into())
        } else {
            scripted(req, nth)
        }
    }));
    let out = MllmParser::new(model.clone()).parse(&panorama()).unwrap();
    let l3: Vec<_> = out
        .calls
        .iter()
        .filter(|c| c.purpose == "local:3")
        .collect();
    assert_eq!(l3.len(), 2);
    assert!(!l3[0].repaired && l3[0].error.is_some());
    assert_eq!(l3[0].raw_answer, "Sorry, I can only see a wall here.");
    assert!(l3[1].repaired && l3[1].error.is_none());
    let repair = model
        .requests()
        .into_iter()
        .filter(|r| r.purpose == "local:3")
        .nth(1)
        .unwrap();
    let text = repair.messages[1].text();
    assert!(
        text.contains("Sorry, I can only see a wall here."),
        "repair shows the raw answer"
    );
    assert!(
        text.contains("\"information_richness\""),
        "repair shows the schema"
    );
    assert_eq!(repair.messages[1].images().count(), 0);
    assert_eq!(out.locals[2].direction, 3);
}

#[test]
fn a_second_bad_answer_leaves_that_view_unavailable_and_keeps_the_others() {
    let model = Arc::new(FakeModel::new(0, |req: &ChatRequest, nth| {
        if req.purpose == "local:4" {
            Ok(format!("still not json {nth}"))
        } else {
            scripted(req, nth)
        }
    }));
    let out = MllmParser::new(model).parse(&panorama()).unwrap();
    assert_eq!(out.available(), vec![1, 2, 3, 5, 6]);
    assert_eq!(out.unavailable, vec![4]);
    assert!(out.global.is_some() && out.is_partial());
    assert_eq!(out.calls.len(), 8, "7 calls and the repair");
    let l4: Vec<_> = out
        .calls
        .iter()
        .filter(|c| c.purpose == "local:4")
        .collect();
    assert_eq!(
        l4[1].raw_answer, "still not json 1",
        "the raw answers are kept"
    );
    assert_eq!(out.failures.len(), 1);
    let f = &out.failures[0];
    assert_eq!(f.purpose, "local:4");
    assert_eq!(f.kind, FailureKind::Answer);
    assert!(!f.retried && f.error.contains("repair"), "{}", f.error);
}

#[test]
fn a_failed_global_summary_leaves_the_locals() {
    let model = Arc::new(FakeModel::new(0, |req: &ChatRequest, nth| {
        if req.purpose == "global" {
            Err(ModelError::Timeout {
                url: "http://localhost:1".into(),
                seconds: 30.0,
            })
        } else {
            scripted(req, nth)
        }
    }));
    let out = MllmParser::new(model).parse(&panorama()).unwrap();
    assert_eq!(out.global, None);
    assert_eq!(out.locals.len(), 6);
    assert!(out.unavailable.is_empty() && out.is_partial());
    assert_eq!(out.calls.len(), 7);
    assert!(out.calls.iter().any(
        |c| c.purpose == "global" && c.error.as_deref().is_some_and(|e| e.contains("timeout"))
    ));
    assert_eq!(out.failures.len(), 1);
    assert_eq!(out.failures[0].purpose, "global");
    assert_eq!(out.failures[0].kind, FailureKind::Model);
}

#[test]
fn every_call_failing_is_an_empty_parse_not_an_error() {
    let model = Arc::new(FakeModel::new(0, |_: &ChatRequest, _| {
        Err(ModelError::Unreachable {
            url: "http://localhost:1".into(),
            detail: "connection refused".into(),
        })
    }));
    let out = MllmParser::new(model).parse(&panorama()).unwrap();
    assert!(out.locals.is_empty() && out.global.is_none());
    assert_eq!(out.unavailable, vec![1, 2, 3, 4, 5, 6]);
    assert_eq!(out.failures.len(), 7);
}

#[test]
fn retries_ask_a_failed_call_again_and_recover() {
    // every call fails on its first attempt (an error) and its second (garbage twice: the
    // answer and its repair), then answers
    let model = Arc::new(FakeModel::new(0, |req: &ChatRequest, nth| match nth {
        0 => Err(ModelError::Status {
            url: "http://localhost:1".into(),
            status: 500,
            body: "overloaded".into(),
        }),
        _ => scripted(req, nth),
    }));
    let out = MllmParser::new(model.clone())
        .with_retries(2)
        .parse(&panorama())
        .unwrap();
    assert!(!out.is_partial(), "{:?}", out.unavailable);
    assert_eq!(out.calls.len(), 14, "each of the 7 calls twice");
    assert_eq!(out.failures.len(), 7);
    assert!(out.failures.iter().all(|f| f.retried && f.attempt == 0));
    // without retries the same server leaves every part unavailable
    let model = Arc::new(FakeModel::new(0, |req: &ChatRequest, nth| match nth {
        0 => Err(ModelError::Status {
            url: "http://localhost:1".into(),
            status: 500,
            body: "overloaded".into(),
        }),
        _ => scripted(req, nth),
    }));
    let out = MllmParser::new(model).parse(&panorama()).unwrap();
    assert_eq!(out.unavailable.len(), 6);
    assert!(out.global.is_none());
}

#[test]
fn a_cancelled_call_is_an_error_not_a_failure_and_is_not_retried() {
    let model = Arc::new(FakeModel::new(0, |req: &ChatRequest, nth| {
        if req.purpose == "local:2" {
            Err(ModelError::Interrupted)
        } else {
            scripted(req, nth)
        }
    }));
    let err = MllmParser::new(model.clone())
        .with_retries(3)
        .parse(&panorama())
        .unwrap_err();
    assert!(
        matches!(
            &err,
            SceneParseError::Model {
                source: ModelError::Interrupted,
                ..
            }
        ),
        "{err}"
    );
    let local2 = model
        .requests()
        .iter()
        .filter(|r| r.purpose == "local:2")
        .count();
    assert_eq!(local2, 1, "a cancelled call is not asked again");
}

#[test]
fn no_views_is_an_error() {
    let model = Arc::new(FakeModel::new(0, scripted));
    let err = MllmParser::new(model.clone())
        .parse(&PanoramaInput {
            views: vec![],
            target: "sofa".into(),
        })
        .unwrap_err();
    assert!(matches!(err, SceneParseError::NoViews));
    assert!(model.requests().is_empty());
}
