//! The published JSON Schemas in `crates/panorama/schemas/` equal what the code states in
//! prompts and requests. Run with `UPDATE_SCHEMAS=1` to rewrite the files after a change.

use panonav_panorama::{Decision, GlobalSummary, LocalDescription};
use serde_json::Value;
use std::path::Path;

fn check(name: &str, schema: Value) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("schemas")
        .join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(&schema).unwrap() + "\n";
    if std::env::var_os("UPDATE_SCHEMAS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
    }
    let published = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run the tests with UPDATE_SCHEMAS=1 to write it",
            path.display()
        )
    });
    let published: Value = serde_json::from_str(&published).unwrap();
    assert_eq!(
        published,
        schema,
        "{} is out of date; run the tests with UPDATE_SCHEMAS=1",
        path.display()
    );
}

#[test]
fn published_schemas_are_current() {
    check("local_description", LocalDescription::json_schema());
    check("global_summary", GlobalSummary::json_schema());
    check("decision", Decision::json_schema());
}

#[test]
fn schemas_name_every_serialised_field() {
    let props = |s: Value| -> Vec<String> {
        s["properties"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect()
    };
    let d = serde_json::to_value(Decision {
        direction: 1,
        found: true,
        reason: "r".into(),
    })
    .unwrap();
    for k in d.as_object().unwrap().keys() {
        assert!(props(Decision::json_schema()).contains(k), "{k}");
    }
    let g = serde_json::to_value(GlobalSummary {
        objects: vec![],
        room_type: "x".into(),
        description: "y".into(),
        floor: None,
    })
    .unwrap();
    for k in g.as_object().unwrap().keys() {
        assert!(props(GlobalSummary::json_schema()).contains(k), "{k}");
    }
    let l: LocalDescription = serde_json::from_str(
        r#"{"direction":1,"objects":[{"name":"a","dot":[1,2],"distance":"near","confidence":0.5}],"relations":[{"subject":"a","relation":"on","object":"b"}],"room_type":"x","target_likelihood":0.1,"information_richness":0.2,"explorable":true,"notes":"n"}"#,
    )
    .unwrap();
    let v = serde_json::to_value(&l).unwrap();
    for k in v.as_object().unwrap().keys() {
        assert!(props(LocalDescription::json_schema()).contains(k), "{k}");
    }
    let obj_props =
        LocalDescription::json_schema()["properties"]["objects"]["items"]["properties"].clone();
    for k in v["objects"][0].as_object().unwrap().keys() {
        assert!(obj_props.get(k).is_some(), "{k}");
    }
}
