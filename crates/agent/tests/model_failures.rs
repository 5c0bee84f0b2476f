//! Model failures are counted, never hidden: a scripted OpenAI-compatible server fails one of the
//! seven parse calls of every step (or the global summary, or every call once), and the
//! evaluation's records, summary rows and episode logs say so, while the decision uses what is
//! left (never a one-step image request to the text model). `--on-model-failure abort` makes
//! an error record; `retry:N` recovers; one-step mode never parses.

mod common;
use common::xdg;
use panonav_agent::client::{ModelConfig, OpenAiClient};
use panonav_agent::episode::OnModelFailure;
use panonav_agent::eval::{run_eval, summarize, EpisodeRecord, EvalOptions};
use panonav_agent::mcap_log::read_log;
use panonav_agent::setup::{Backends, RunOptions};
use panonav_agent::testing::{RecordedRequest, ScriptedReply, ScriptedServer};
use panonav_panorama::ChatModel;
use panonav_sim::episodes::generate::{generate_set, SetSpec};
use panonav_sim::episodes::EpisodeSet;
use serde_json::Value;
use std::collections::HashSet;
use std::hash::{Hash, Hasher};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// One generated episode.
fn one_episode(dir: &Path) -> EpisodeSet {
    generate_set(
        &SetSpec {
            seed: 7,
            houses: 1,
            episodes_per_house: 1,
            ..Default::default()
        },
        dir,
    )
    .unwrap()
}

/// An HTTP client of `server` that does not retry by itself (each failure reaches the agent).
fn client(server: &ScriptedServer) -> Arc<dyn ChatModel> {
    let mut c = ModelConfig::new(server.url(), "scripted");
    c.retries = 0;
    c.connect_timeout_s = 2.0;
    c.timeout_s = 20.0;
    Arc::new(OpenAiClient::new(c).unwrap())
}

fn both(server: &ScriptedServer) -> Backends {
    Backends {
        mllm: Some(client(server)),
        llm: Some(client(server)),
    }
}

fn eval(set: &EpisodeSet, out: &Path, run: RunOptions, backends: &Backends) -> EpisodeRecord {
    xdg();
    let opts = EvalOptions {
        run,
        out_dir: out.to_path_buf(),
        write_logs: true,
        ..Default::default()
    };
    let mut recs = run_eval(set, &opts, backends, &AtomicBool::new(false), &|_| {}).unwrap();
    assert_eq!(recs.len(), 1);
    recs.remove(0)
}

fn options(on_model_failure: OnModelFailure) -> RunOptions {
    RunOptions {
        max_steps: 40,
        rig_360: true,
        on_model_failure,
        ..Default::default()
    }
}

// ---- what the server sees ------------------------------------------------------------------

fn kind(body: &Value) -> String {
    body["response_format"]["json_schema"]["name"]
        .as_str()
        .unwrap_or("")
        .to_string()
}

/// All text of a request's messages.
fn texts(body: &Value) -> String {
    let mut out = String::new();
    for m in body["messages"].as_array().into_iter().flatten() {
        match &m["content"] {
            Value::String(s) => out.push_str(s),
            Value::Array(parts) => {
                for p in parts {
                    if let Some(t) = p["text"].as_str() {
                        out.push_str(t);
                        out.push('\n');
                    }
                }
            }
            _ => {}
        }
    }
    out
}

fn images(body: &Value) -> usize {
    body["messages"]
        .as_array()
        .into_iter()
        .flatten()
        .flat_map(|m| m["content"].as_array().into_iter().flatten())
        .filter(|p| p["type"] == "image_url")
        .count()
}

/// The local description request of `direction`.
fn is_local(body: &Value, direction: u8) -> bool {
    kind(body) == "local_description"
        && texts(body).contains(&format!("Set \"direction\" to {direction}."))
}

const LOCAL: &str = r#"{"objects": [{"name": "chair", "dot": [4, 2], "distance": "mid"}], "relations": [], "room_type": "dining room", "target_likelihood": 0.2, "information_richness": 0.5, "explorable": true}"#;
const GLOBAL: &str = r#"{"objects": ["chair", "table"], "room_type": "dining room", "description": "A dining room with a table and chairs (GLOBAL-MARK)."}"#;
const AHEAD: &str = r#"{"direction": 1, "found": false, "reason": "unexplored ahead"}"#;

fn generic(r: &RecordedRequest) -> ScriptedReply {
    let body = r.json().unwrap_or_default();
    ScriptedReply::chat(match kind(&body).as_str() {
        "local_description" => LOCAL,
        "global_summary" => GLOBAL,
        _ => AHEAD,
    })
}

fn bodies(server: &ScriptedServer, k: &str) -> Vec<Value> {
    server
        .requests()
        .iter()
        .filter_map(|r| r.json())
        .filter(|b| kind(b) == k)
        .collect()
}

fn fallback_events(record: &EpisodeRecord) -> Vec<Value> {
    let log = read_log(record.log.as_ref().expect("a log")).unwrap();
    log.on_topic("/panonav/fallback")
        .map(|m| m.json().unwrap())
        .collect()
}

// ---- the tests -----------------------------------------------------------------------------

#[test]
fn one_failing_view_of_seven_leaves_the_other_six_and_is_counted_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    let set = one_episode(dir.path());
    // the local description of direction 3 always fails (HTTP 500), every other call answers
    let server = ScriptedServer::start(|r| {
        let body = r.json().unwrap_or_default();
        if is_local(&body, 3) {
            ScriptedReply::new(500, r#"{"error":{"message":"CUDA out of memory"}}"#)
        } else {
            generic(r)
        }
    });
    let out = dir.path().join("res");
    let rec = eval(&set, &out, options(OnModelFailure::Skip), &both(&server));
    assert_eq!(rec.error, None, "skip goes on");
    assert!(rec.decisions >= 2, "{rec:?}");
    let f = &rec.model_failures;
    // one failed call per decision step (the approach parses only the forward view, 1)
    assert_eq!(f.failed_calls, rec.decisions, "{f:?}");
    assert_eq!(f.unavailable_views, rec.decisions, "{f:?}");
    assert_eq!(f.parse_fallbacks, rec.decisions, "{f:?}");
    assert_eq!((f.missing_summaries, f.decision_fallbacks), (0, 0), "{f:?}");
    assert_eq!(rec.fallbacks, 0);

    // every decision was the text-only decoupled one, over the five other directions and the
    // global summary; never a one-step request with the images
    let decisions = bodies(&server, "decision");
    assert_eq!(decisions.len(), rec.decisions);
    for d in &decisions {
        assert_eq!(images(d), 0, "an image request to the text model");
        let text = texts(d);
        assert!(text.contains("The robot sees 5 directions"), "{text}");
        assert!(!text.contains("direction 3 ("), "{text}");
        assert!(text.contains("direction 4 (180° behind)"), "{text}");
        assert!(
            text.contains("GLOBAL-MARK"),
            "the global summary is used: {text}"
        );
        let allowed =
            &d["response_format"]["json_schema"]["schema"]["properties"]["direction"]["enum"];
        assert_eq!(allowed, &serde_json::json!([1, 2, 4, 5, 6]));
    }

    // the summary row and its files carry the counts and the backends
    let s = summarize(std::slice::from_ref(&rec));
    assert_eq!(&s.overall.model_failures, f);
    assert!(s.overall.parser.starts_with("mllm:") && s.overall.decider.starts_with("llm:"));
    assert!(!s.overall.ground_truth);
    let csv = s.to_csv();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("failed_calls"), rec.decisions.to_string());
    assert_eq!(col("parse_fallbacks"), rec.decisions.to_string());
    assert_eq!(col("decision_fallbacks"), "0");
    assert_eq!(col("ground_truth"), "false");
    let md = s.to_markdown();
    assert!(
        md.contains("| failed calls | repaired answers | parse fallbacks | decision fallbacks |")
    );
    assert!(!md.contains("GROUND TRUTH"), "{md}");

    // each unavailable view is a fallback event in the log
    let events = fallback_events(&rec);
    assert_eq!(events.len(), rec.decisions, "{events:?}");
    for e in &events {
        assert_eq!(e["event"], "view_unavailable");
        assert_eq!(e["direction"], 3);
        assert_eq!(e["purpose"], "local:3");
        assert_eq!(e["policy"], "skip");
        assert!(e["error"].as_str().unwrap().contains("HTTP 500"), "{e}");
    }
    let log = read_log(rec.log.as_ref().unwrap()).unwrap();
    let parse = log
        .on_topic("/panonav/parse")
        .next()
        .unwrap()
        .json()
        .unwrap();
    assert_eq!(parse["unavailable"], serde_json::json!([3]));
    assert_eq!(parse["locals"].as_array().unwrap().len(), 5);
    assert!(log.metadata["result"]["model_failures"].contains("\"parse_fallbacks\""));
}

#[test]
fn a_failed_global_summary_leaves_the_decision_to_the_local_descriptions() {
    let dir = tempfile::tempdir().unwrap();
    let set = one_episode(dir.path());
    // the summary is unreadable, its repair too
    let server = ScriptedServer::start(|r| {
        let body = r.json().unwrap_or_default();
        if kind(&body) == "global_summary" {
            ScriptedReply::chat("I am unable to summarise these images.")
        } else {
            generic(r)
        }
    });
    let rec = eval(
        &set,
        &dir.path().join("res"),
        options(OnModelFailure::Skip),
        &both(&server),
    );
    let f = &rec.model_failures;
    assert!(rec.decisions >= 2, "{rec:?}");
    // per step one failed call (the answer and its repair, unreadable)
    assert!(f.failed_calls >= rec.decisions, "{f:?}");
    assert_eq!(f.missing_summaries, rec.decisions, "{f:?}");
    assert_eq!(f.parse_fallbacks, rec.decisions, "{f:?}");
    assert_eq!((f.unavailable_views, f.decision_fallbacks), (0, 0), "{f:?}");
    for d in bodies(&server, "decision") {
        assert_eq!(images(&d), 0);
        let text = texts(&d);
        assert!(text.contains("The robot sees 6 directions"), "{text}");
        assert!(
            text.contains(panonav_panorama::requests::NO_GLOBAL_SUMMARY),
            "{text}"
        );
    }
    let events = fallback_events(&rec);
    assert!(events
        .iter()
        .all(|e| e["event"] == "no_global_summary" && e["purpose"] == "global"));
    // no summary, nothing remembered
    let log = read_log(rec.log.as_ref().unwrap()).unwrap();
    for m in log.on_topic("/panonav/memory") {
        assert_eq!(m.json().unwrap()["entries"], serde_json::json!([]));
    }
}

#[test]
fn abort_ends_the_episode_at_the_failure_as_an_error_record() {
    let dir = tempfile::tempdir().unwrap();
    let set = one_episode(dir.path());
    let server = ScriptedServer::start(|r| {
        let body = r.json().unwrap_or_default();
        if is_local(&body, 3) {
            ScriptedReply::new(500, "overloaded")
        } else {
            generic(r)
        }
    });
    let rec = eval(
        &set,
        &dir.path().join("res"),
        options(OnModelFailure::Abort),
        &both(&server),
    );
    let err = rec.error.as_deref().expect("an error record");
    assert!(err.contains("--on-model-failure abort"), "{err}");
    assert!(err.contains("local:3") && err.contains("HTTP 500"), "{err}");
    assert!(!rec.success);
    assert_eq!(rec.decisions, 0, "nothing decided after the failure");
    assert!(
        bodies(&server, "decision").is_empty(),
        "no decision was asked for"
    );
    assert_eq!(rec.model_failures.failed_calls, 1);
    let s = summarize(std::slice::from_ref(&rec));
    assert_eq!((s.overall.errors, s.overall.success_rate), (1, 0.0));
    let events = fallback_events(&rec);
    assert_eq!(events.last().unwrap()["event"], "abort");
    assert_eq!(events.last().unwrap()["purpose"], "local:3");
}

#[test]
fn retry_recovers_from_a_server_that_fails_each_call_once() {
    let dir = tempfile::tempdir().unwrap();
    let set = one_episode(dir.path());
    // the reference: a server that never fails
    let good = ScriptedServer::start(generic);
    let reference = eval(
        &set,
        &dir.path().join("good"),
        options(OnModelFailure::Skip),
        &both(&good),
    );
    // each distinct request fails the first time it is sent (HTTP 503), then answers
    let seen = Arc::new(Mutex::new(HashSet::new()));
    let s2 = seen.clone();
    let flaky = ScriptedServer::start(move |r| {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        r.body.hash(&mut h);
        if s2.lock().unwrap().insert(h.finish()) {
            ScriptedReply::new(503, "warming up")
        } else {
            generic(r)
        }
    });
    let rec = eval(
        &set,
        &dir.path().join("flaky"),
        options(OnModelFailure::Retry(2)),
        &both(&flaky),
    );
    let f = &rec.model_failures;
    assert_eq!(rec.error, None);
    // at least the 6 + 1 parse calls and the decision of the first step failed once (later
    // decision prompts may repeat an earlier one word for word: those answer at once)
    assert!(f.failed_calls >= 8, "{f:?}");
    assert_eq!(
        f.retried_calls, f.failed_calls,
        "every failure was asked again"
    );
    assert_eq!(
        (
            f.parse_fallbacks,
            f.unavailable_views,
            f.missing_summaries,
            f.decision_fallbacks
        ),
        (0, 0, 0, 0),
        "{f:?}"
    );
    // the same episode as with a server that never fails
    assert_eq!(rec.trajectory, reference.trajectory);
    assert_eq!(rec.success, reference.success);
    assert_eq!(rec.model_calls, reference.model_calls + f.failed_calls);
    let events = fallback_events(&rec);
    assert_eq!(events.len(), f.retried_calls);
    assert!(events
        .iter()
        .all(|e| e["event"] == "retry" && e["policy"] == "retry:2"));
    // the same flaky server under skip: every part of the first step is unavailable
    let seen_skip = Arc::new(Mutex::new(HashSet::new()));
    let s3 = seen_skip.clone();
    let flaky2 = ScriptedServer::start(move |r| {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        r.body.hash(&mut h);
        if s3.lock().unwrap().insert(h.finish()) {
            ScriptedReply::new(503, "warming up")
        } else {
            generic(r)
        }
    });
    let skip = eval(
        &set,
        &dir.path().join("skip"),
        options(OnModelFailure::Skip),
        &both(&flaky2),
    );
    assert!(skip.model_failures.parse_fallbacks >= 1, "{skip:?}");
    assert_eq!(skip.model_failures.retried_calls, 0);
    drop(seen);
}

#[test]
fn one_step_mode_never_parses_not_even_while_approaching() {
    let dir = tempfile::tempdir().unwrap();
    let set = one_episode(dir.path());
    // the one-step model always claims the target ahead: the agent approaches by asking it
    // about the forward view and stops where the way ahead is blocked
    let server = ScriptedServer::start(|r| {
        let body = r.json().unwrap_or_default();
        if kind(&body) == "decision" {
            ScriptedReply::chat(r#"{"direction": 1, "found": true, "reason": "it is ahead"}"#)
        } else {
            ScriptedReply::new(400, "the parser must not be called in one-step mode")
        }
    });
    let backends = Backends {
        mllm: Some(client(&server)),
        llm: None,
    };
    let run = RunOptions {
        one_step: true,
        max_steps: 60,
        rig_360: true,
        ..Default::default()
    };
    let rec = eval(&set, &dir.path().join("res"), run, &backends);
    assert_eq!(rec.error, None);
    let reqs = server.requests();
    let kinds: HashSet<String> = reqs
        .iter()
        .map(|r| kind(&r.json().unwrap_or_default()))
        .collect();
    assert_eq!(kinds, HashSet::from(["decision".to_string()]), "{kinds:?}");
    let approach: Vec<_> = reqs
        .iter()
        .filter_map(|r| r.json())
        .filter(|b| images(b) == 2)
        .collect();
    assert!(
        !approach.is_empty(),
        "the approach asks about the forward view (its image and dots)"
    );
    assert!(rec.called_stop, "found and blocked: Stop ({rec:?})");
    assert_eq!(rec.model_failures.failed_calls, 0);
}
