//! What changed between two revisions of a plan, key by key (for "the plan changed" messages).

use std::collections::BTreeSet;

/// Dotted keys whose values differ between two plan texts, as `key: old -> new` lines
/// (`(none)` where a side lacks the key), in full. Arrays of tables (`[[config]]`, `[[design]]`)
/// are compared entry by entry (`config[2]: ...`).
pub fn diff(old: &str, new: &str) -> Vec<String> {
    let (Ok(a), Ok(b)) = (old.parse::<toml::Table>(), new.parse::<toml::Table>()) else {
        return vec!["(the earlier plan no longer parses; compare the copies in plans/)".into()];
    };
    let mut out = Vec::new();
    walk("", &a, &b, &mut out);
    out
}

fn walk(prefix: &str, a: &toml::Table, b: &toml::Table, out: &mut Vec<String>) {
    let keys: BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for k in keys {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match (a.get(k), b.get(k)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => walk(&key, x, y, out),
            (x, y) if x == y => {}
            (Some(toml::Value::Array(x)), Some(toml::Value::Array(y)))
                if x.iter().chain(y).all(toml::Value::is_table) =>
            {
                for i in 0..x.len().max(y.len()) {
                    match (x.get(i), y.get(i)) {
                        (a, b) if a == b => {}
                        (a, b) => out.push(format!("{key}[{}]: {} -> {}", i + 1, show(a), show(b))),
                    }
                }
            }
            (x, y) => out.push(format!("{key}: {} -> {}", show(x), show(y))),
        }
    }
}

fn show(v: Option<&toml::Value>) -> String {
    match v {
        None => "(none)".into(),
        Some(v) => v.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_changed_added_and_removed_keys() {
        let old = "[sweep]\nname = 'a'\n[budget]\nepochs = 20\nnum_envs = 8\n";
        let new = "[sweep]\nname = 'a'\nseeds = [0, 1]\n[budget]\nepochs = 40\n";
        assert_eq!(
            diff(old, new),
            ["budget.epochs: 20 -> 40", "budget.num_envs: 8 -> (none)", "sweep.seeds: (none) -> [0, 1]"]
        );
        assert!(diff(old, old).is_empty());
        // Arrays of tables entry by entry, in full however long.
        let long: String = (0..30).map(|i| format!("\"R{i}\"")).collect::<Vec<_>>().join(", ");
        let a = "[[config]]\nlabel = 'B1'\nregions = []\n".to_string();
        let b = format!("{a}[[config]]\nlabel = 'many'\nregions = [{long}]\n");
        let d = diff(&a, &b);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(d[0].starts_with("config[2]: (none) -> ") && d[0].contains("\"R29\""), "{d:?}");
    }
}
