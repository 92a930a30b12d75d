//! Differences between two JSON documents by key path, for messages that
//! say exactly which setting changed (`ppo.learning_rate: saved 0.0003, now
//! 0.001`): objects are compared key by key, recursively; anything else
//! (numbers, strings, arrays) as a whole. [`written`] makes the documents
//! as they are written to a file, so f32 settings keep their short form.

use serde_json::Value;

/// `value` as its JSON text reads back: unlike `serde_json::to_value`, an
/// f32 0.001 stays 0.001 rather than becoming 0.0010000000474974513.
pub fn written(value: &impl serde::Serialize) -> serde_json::Result<Value> {
    serde_json::from_str(&serde_json::to_string(value)?)
}

/// One differing entry: its dotted key path and its value on each side
/// (`None` where the key is absent).
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    pub path: String,
    pub before: Option<Value>,
    pub after: Option<Value>,
}

impl Change {
    /// `path: saved BEFORE, now AFTER`, with the caller's words for the two sides.
    pub fn describe(&self, before: &str, after: &str) -> String {
        format!("{}: {before} {}, {after} {}", self.path, show(&self.before), show(&self.after))
    }
}

/// A value as a person reads it: strings without quotes, the rest as compact JSON.
fn show(v: &Option<Value>) -> String {
    match v {
        None => "(absent)".into(),
        Some(Value::String(s)) => s.clone(),
        Some(v) => v.to_string(),
    }
}

/// Every entry where `before` and `after` differ, in key order, with paths
/// under `prefix` (`""` for none).
pub fn diff(prefix: &str, before: &Value, after: &Value) -> Vec<Change> {
    let mut out = Vec::new();
    walk(prefix, Some(before), Some(after), &mut out);
    out
}

fn walk(path: &str, before: Option<&Value>, after: Option<&Value>, out: &mut Vec<Change>) {
    if let (Some(Value::Object(a)), Some(Value::Object(b))) = (before, after) {
        let mut keys: Vec<&String> = a.keys().chain(b.keys().filter(|k| !a.contains_key(*k))).collect();
        keys.sort();
        for k in keys {
            let sub = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
            walk(&sub, a.get(k), b.get(k), out);
        }
    } else if before != after {
        out.push(Change { path: path.to_string(), before: before.cloned(), after: after.cloned() });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn names_each_differing_key_path() {
        let saved = json!({"seed": 0, "ppo": {"learning_rate": 0.0003, "hidden": [64, 64]}, "game": "sumo-ants"});
        let now = json!({"seed": 0, "ppo": {"learning_rate": 0.001, "hidden": [64, 32]}, "extra": true});
        let lines: Vec<String> = diff("", &saved, &now).iter().map(|c| c.describe("saved", "now")).collect();
        assert_eq!(
            lines,
            [
                "extra: saved (absent), now true",
                "game: saved sumo-ants, now (absent)",
                "ppo.hidden: saved [64,64], now [64,32]",
                "ppo.learning_rate: saved 0.0003, now 0.001",
            ]
        );
        assert_eq!(diff("run", &json!({"a": 1}), &json!({"a": 1})), []);
        assert_eq!(diff("run", &json!({"a": 1}), &json!({"a": 2}))[0].path, "run.a");
        let (a, b) = (written(&[0.003f32]).unwrap(), written(&[0.001f32]).unwrap());
        assert_eq!(diff("lr", &a, &b)[0].describe("saved", "now"), "lr: saved [0.003], now [0.001]");
    }
}
