//! Property tests: the answer parser never panics, on arbitrary text and on mutated valid
//! answers, and a valid answer survives being wrapped in prose or fences.

use panonav_panorama::{parse_answer, Decision, GlobalSummary, LocalDescription};
use proptest::prelude::*;

const VALID: &[&str] = &[
    r#"{"direction": 3, "found": false, "reason": "the hallway leads on"}"#,
    r#"{"objects": [{"name": "sofa", "dot": [4, 2], "distance": "near"}], "relations": [{"subject": "sofa", "relation": "left of", "object": "tv"}], "room_type": "living room", "target_likelihood": 0.7, "information_richness": 0.4, "explorable": true}"#,
    r#"{"objects": ["sofa", "tv"], "room_type": "living room", "description": "a living room"}"#,
    "{'direction': '2', 'found': True, 'reason': 'it\\'s there (3,4)'}",
];

fn all_parsers(s: &str) {
    let _ = parse_answer::<Decision>(s);
    let _ = parse_answer::<LocalDescription>(s);
    let _ = parse_answer::<GlobalSummary>(s);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(s in any::<String>()) {
        all_parsers(&s);
    }

    #[test]
    fn json_ish_text_never_panics(s in r#"[\{\}\[\]\(\)"':,0-9a-zA-Z%\.\- \n`İ°“”\\]{0,200}"#) {
        all_parsers(&s);
    }

    #[test]
    fn mutated_valid_answers_never_panic(
        which in 0..VALID.len(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..3, any::<char>()), 1..8),
    ) {
        let mut chars: Vec<char> = VALID[which].chars().collect();
        for (idx, op, c) in edits {
            if chars.is_empty() { break; }
            let i = idx.index(chars.len());
            match op {
                0 => { chars.remove(i); }
                1 => chars.insert(i, c),
                _ => chars[i] = c,
            }
        }
        let s: String = chars.into_iter().collect();
        all_parsers(&s);
        // Truncations of the mutated text too.
        for cut in (0..s.len()).step_by(7).filter(|&k| s.is_char_boundary(k)) {
            all_parsers(&s[..cut]);
        }
    }

    #[test]
    fn wrapped_decisions_still_parse(
        dir in 1u8..=6,
        found in any::<bool>(),
        reason in "[a-zA-Z ,.()0-9]{0,40}",
        before in "[a-zA-Z .]{0,60}",
        after in "[a-zA-Z .]{0,60}",
        fence in any::<bool>(),
    ) {
        let d = Decision { direction: dir, found, reason: reason.trim().to_string() };
        let json = serde_json::to_string(&d).unwrap();
        let body = if fence { format!("```json\n{json}\n```") } else { json };
        let text = format!("{before}\n{body}\n{after}");
        prop_assert_eq!(parse_answer::<Decision>(&text).unwrap(), d);
    }

    #[test]
    fn deep_nesting_is_rejected_not_overflowing(n in 60usize..3000) {
        let s = "[".repeat(n) + "{\"direction\": 1}" + &"]".repeat(n);
        let _ = parse_answer::<Decision>(&s);
        let s = "{\"a\":".repeat(n) + "1" + &"}".repeat(n);
        let _ = parse_answer::<GlobalSummary>(&s);
    }
}
