//! Realistic malformed model answers under `tests/fixtures/`: each `KIND_*.txt` must parse to
//! the value in its `.expected.json`; each `garbage_KIND_*.txt` must be rejected with the raw
//! text kept in the error.

use panonav_panorama::{
    parse_answer, Answer, AnswerError, Decision, GlobalSummary, LocalDescription,
};
use serde::de::DeserializeOwned;
use std::fmt::Debug;
use std::path::{Path, PathBuf};

fn fixtures() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    v.sort();
    v
}

fn check_good<T: Answer + DeserializeOwned + PartialEq + Debug>(path: &Path) {
    let raw = std::fs::read_to_string(path).unwrap();
    let exp_path = path.with_extension("expected.json");
    let expected: T = serde_json::from_str(
        &std::fs::read_to_string(&exp_path)
            .unwrap_or_else(|e| panic!("{}: {e}", exp_path.display())),
    )
    .unwrap_or_else(|e| panic!("{}: {e}", exp_path.display()));
    let got = parse_answer::<T>(&raw).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(got, expected, "{}", path.display());
}

fn check_garbage<T: Answer + Debug>(path: &Path) {
    let raw = std::fs::read_to_string(path).unwrap();
    let err: AnswerError = match parse_answer::<T>(&raw) {
        Ok(v) => panic!("{}: garbage was accepted as {v:?}", path.display()),
        Err(e) => e,
    };
    assert_eq!(err.raw, raw, "{}", path.display());
    assert_eq!(err.expected, T::NAME);
    assert!(!err.message.is_empty());
    assert!(err.to_string().contains("repair prompt"), "{err}");
}

#[test]
fn every_fixture_parses_as_expected_or_is_rejected() {
    let mut good = 0;
    let mut garbage = 0;
    for p in fixtures() {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if let Some(rest) = name.strip_prefix("garbage_") {
            garbage += 1;
            match rest.split('_').next().unwrap() {
                "decision" => check_garbage::<Decision>(&p),
                "local" => check_garbage::<LocalDescription>(&p),
                "global" => check_garbage::<GlobalSummary>(&p),
                other => panic!("{name}: unknown kind {other}"),
            }
        } else {
            good += 1;
            match name.split('_').next().unwrap() {
                "decision" => check_good::<Decision>(&p),
                "local" => check_good::<LocalDescription>(&p),
                "global" => check_good::<GlobalSummary>(&p),
                other => panic!("{name}: unknown kind {other}"),
            }
        }
    }
    assert!(good >= 15, "only {good} parseable fixtures");
    assert!(garbage >= 5, "only {garbage} garbage fixtures");
}

#[test]
fn strict_serialisation_round_trips_through_the_parser() {
    for p in fixtures() {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.starts_with("garbage_") {
            continue;
        }
        let raw = std::fs::read_to_string(&p).unwrap();
        match name.split('_').next().unwrap() {
            "decision" => {
                let v = parse_answer::<Decision>(&raw).unwrap();
                assert_eq!(
                    parse_answer::<Decision>(&serde_json::to_string(&v).unwrap()).unwrap(),
                    v
                );
            }
            "local" => {
                let v = parse_answer::<LocalDescription>(&raw).unwrap();
                assert_eq!(
                    parse_answer::<LocalDescription>(&serde_json::to_string_pretty(&v).unwrap())
                        .unwrap(),
                    v
                );
            }
            _ => {
                let v = parse_answer::<GlobalSummary>(&raw).unwrap();
                assert_eq!(
                    parse_answer::<GlobalSummary>(&serde_json::to_string(&v).unwrap()).unwrap(),
                    v
                );
            }
        }
    }
}
