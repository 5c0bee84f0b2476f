//! The decision and one-step requests: memory exactly when the policy says so, every direction
//! with its angle, the target, the schema.

use image::RgbImage;
use panonav_memory::{MemoryPolicy, MemoryQueue};
use panonav_panorama::{
    decision_request, onestep_request, parse_decision, Direction, DotGrid, GlobalSummary,
    LocalDescription, PromptSet, ViewInput, ViewSet,
};
use std::sync::Arc;

fn locals(set: ViewSet) -> Vec<LocalDescription> {
    set.directions()
        .into_iter()
        .map(|d| LocalDescription {
            direction: d.index(),
            objects: vec![],
            relations: vec![],
            room_type: format!("room-{}", d.index()),
            target_likelihood: 0.1,
            information_richness: 0.5,
            explorable: true,
            walkable: None,
            notes: None,
        })
        .collect()
}

fn global() -> GlobalSummary {
    GlobalSummary {
        objects: vec!["plant".into()],
        room_type: "hallway".into(),
        description: "a hallway".into(),
        floor: None,
    }
}

fn prompt(memory: &MemoryQueue<String>, policy: MemoryPolicy) -> String {
    let req = decision_request(
        &PromptSet::builtin(),
        "toilet",
        &locals(ViewSet::Six),
        Some(&global()),
        memory,
        policy,
    )
    .unwrap();
    assert_eq!(req.purpose, "decision");
    assert!(
        req.messages.iter().all(|m| m.images().count() == 0),
        "the decision is text only"
    );
    req.messages
        .iter()
        .map(|m| m.text())
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn memory_enters_exactly_when_the_policy_says() {
    let mut q = MemoryQueue::new(3).unwrap();
    let entries = [
        "kitchen with a fridge (memory A)",
        "hallway with a plant (memory B)",
        "bedroom with a bed (memory C)",
    ];
    for (k, e) in entries.iter().enumerate() {
        q.push(e.to_string());
        let n = k + 1;
        let when_full = prompt(&q, MemoryPolicy::WhenFull);
        let always = prompt(&q, MemoryPolicy::Always);
        let never = prompt(&q, MemoryPolicy::Never);
        for e in &entries[..n] {
            assert_eq!(
                when_full.contains(e),
                n == 3,
                "when-full after {n} pushes: {e}"
            );
            assert!(always.contains(e), "always after {n} pushes: {e}");
            assert!(!never.contains(e), "never after {n} pushes: {e}");
        }
        assert_eq!(when_full.contains("already visited"), n == 3);
        assert!(!never.contains("already visited"));
    }
    // Oldest first, numbered.
    let full = prompt(&q, MemoryPolicy::WhenFull);
    let a = full.find("1. kitchen with a fridge (memory A)").unwrap();
    let c = full.find("3. bedroom with a bed (memory C)").unwrap();
    assert!(a < c);
    // After one more push the oldest is gone.
    q.push("bathroom (memory D)".into());
    let full = prompt(&q, MemoryPolicy::WhenFull);
    assert!(!full.contains("memory A") && full.contains("memory D"));
    let empty = MemoryQueue::<String>::new(2).unwrap();
    assert!(!prompt(&empty, MemoryPolicy::Always).contains("already visited"));
}

#[test]
fn every_direction_angle_target_and_schema_are_in_the_prompt() {
    let q = MemoryQueue::<String>::new(2).unwrap();
    let text = prompt(&q, MemoryPolicy::WhenFull);
    for d in Direction::all() {
        assert!(text.contains(&d.label()), "{}", d.label());
        assert!(
            text.contains(&format!("room-{}", d.index())),
            "local description of {}",
            d.index()
        );
    }
    assert!(text.contains("direction 6 (60° left)") && text.contains("direction 4 (180° behind)"));
    assert!(text.contains("toilet"));
    assert!(text.contains("a hallway (room: hallway; objects: plant)"));
    assert!(
        text.contains("\"found\"") && text.contains("\"reason\""),
        "schema in the prompt"
    );
}

#[test]
fn schema_limits_the_direction_to_the_offered_views() {
    let q = MemoryQueue::<String>::new(2).unwrap();
    let req = decision_request(
        &PromptSet::builtin(),
        "bed",
        &locals(ViewSet::Three),
        Some(&global()),
        &q,
        MemoryPolicy::WhenFull,
    )
    .unwrap();
    let schema = &req.response_schema.as_ref().unwrap().schema;
    assert_eq!(
        schema["properties"]["direction"]["enum"],
        serde_json::json!([6, 1, 2])
    );
    let text = req.messages[1].text();
    assert!(
        text.contains("direction 6 (60° left), direction 1 (ahead), direction 2 (60° right)"),
        "{text}"
    );
    assert!(!text.contains("direction 3"));
    assert_eq!(
        parse_decision(
            r#"{"direction": 6, "found": false, "reason": "x"}"#,
            &[6, 1, 2]
        )
        .unwrap()
        .direction,
        6
    );
    let err = parse_decision(
        r#"{"direction": 3, "found": false, "reason": "x"}"#,
        &[6, 1, 2],
    )
    .unwrap_err();
    assert!(err.message.contains("6, 1, 2"), "{err}");
}

#[test]
fn a_partial_parse_offers_only_the_available_directions_and_says_there_is_no_summary() {
    let q = MemoryQueue::<String>::new(2).unwrap();
    let five: Vec<LocalDescription> = locals(ViewSet::Six)
        .into_iter()
        .filter(|l| l.direction != 3)
        .collect();
    let req = decision_request(
        &PromptSet::builtin(),
        "bed",
        &five,
        None,
        &q,
        MemoryPolicy::WhenFull,
    )
    .unwrap();
    let schema = &req.response_schema.as_ref().unwrap().schema;
    assert_eq!(
        schema["properties"]["direction"]["enum"],
        serde_json::json!([1, 2, 4, 5, 6])
    );
    let text = req.messages[1].text();
    assert!(text.contains("The robot sees 5 directions"), "{text}");
    assert!(
        !text.contains("direction 3") && !text.contains("room-3"),
        "{text}"
    );
    assert!(text.contains("room-4"), "{text}");
    assert!(
        text.contains(panonav_panorama::requests::NO_GLOBAL_SUMMARY),
        "{text}"
    );
    let err = parse_decision(
        r#"{"direction": 3, "found": false, "reason": "x"}"#,
        &[1, 2, 4, 5, 6],
    )
    .unwrap_err();
    assert!(err.message.contains("1, 2, 4, 5, 6"), "{err}");
}

#[test]
fn onestep_sends_all_images_with_the_decision_schema() {
    let views: Vec<ViewInput> = Direction::all()
        .map(|d| ViewInput {
            direction: d.index(),
            angle_deg: d.angle_deg_clockwise(),
            rgb: Arc::new(RgbImage::new(8, 6)),
            dots: Arc::new(RgbImage::new(8, 6)),
            ground_truth: None,
        })
        .collect();
    let mut q = MemoryQueue::new(1).unwrap();
    q.push("a kitchen (memory X)".to_string());
    let req = onestep_request(
        &PromptSet::builtin(),
        "tv",
        &views,
        DotGrid::default(),
        &q,
        MemoryPolicy::WhenFull,
    )
    .unwrap();
    assert_eq!(req.purpose, "onestep");
    let user = &req.messages[1];
    let imgs: Vec<_> = user.images().collect();
    assert_eq!(imgs.len(), 12);
    for (i, v) in views.iter().enumerate() {
        assert!(Arc::ptr_eq(imgs[2 * i], &v.rgb) && Arc::ptr_eq(imgs[2 * i + 1], &v.dots));
    }
    let text = user.text();
    assert!(text.contains("tv") && text.contains("memory X") && text.contains("6x6"));
    for d in Direction::all() {
        assert!(text.contains(&d.label()));
    }
    assert_eq!(
        req.response_schema.unwrap().schema["properties"]["direction"]["enum"],
        serde_json::json!([1, 2, 3, 4, 5, 6])
    );
}
