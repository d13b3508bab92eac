//! The documents cannot drift from the code: every section the sources,
//! the README, the engineering notes (NOTES.md) and the tests cite exists
//! in the project's MODEL.md, and every field of the problem schema
//! appears in the README's problem-file
//! reference.

use std::collections::BTreeSet;
use std::path::Path;

/// Section ids MODEL.md defines: "## 6. …" → "6", "### 7a. …" → "7a".
fn model_sections() -> BTreeSet<String> {
    let text = std::fs::read_to_string("MODEL.md").unwrap();
    text.lines()
        .filter(|l| l.starts_with("## ") || l.starts_with("### "))
        .filter_map(|l| {
            let id = l.trim_start_matches('#').trim().split('.').next()?;
            (id.chars().next()?.is_ascii_digit()).then(|| id.to_string())
        })
        .collect()
}

/// Every section cited in a text by the section sign (all refer to MODEL.md).
fn citations(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find('§') {
        rest = &rest[i + '§'.len_utf8()..];
        let id: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric())
            .collect();
        if !id.is_empty() {
            out.push(id);
        }
    }
    out
}

fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs" || x == "md") {
            out.push(p);
        }
    }
}

#[test]
fn every_cited_model_section_exists() {
    let sections = model_sections();
    assert!(
        sections.contains("6") && sections.contains("7a"),
        "{sections:?}"
    );
    let mut paths = vec![
        Path::new("README.md").to_path_buf(),
        Path::new("NOTES.md").to_path_buf(),
    ];
    for d in ["src", "tests", "benches"] {
        files(Path::new(d), &mut paths);
    }
    let mut missing = Vec::new();
    for p in paths {
        let text = std::fs::read_to_string(&p).unwrap();
        for id in citations(&text) {
            if !sections.contains(&id) {
                missing.push(format!("{}: §{id}", p.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "cited sections MODEL.md lacks: {missing:?}"
    );
}

fn keys(v: &serde_json::Value, out: &mut BTreeSet<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                out.insert(k.clone());
                keys(x, out);
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
        _ => {}
    }
}

/// Whether `text` has `word` as a whole identifier (not inside a longer one).
fn names(text: &str, word: &str) -> bool {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back().is_none_or(|c| !ident(c));
        let after = text[i + word.len()..]
            .chars()
            .next()
            .is_none_or(|c| !ident(c));
        before && after
    })
}

/// Every field name the schema serialises for the shipped problems (all
/// fields, defaults included) is named in the README.
#[test]
fn every_schema_field_is_in_the_readme() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let mut all = BTreeSet::new();
    for e in std::fs::read_dir("problems").unwrap() {
        let p = e.unwrap().path();
        let spec = slewgear::problem::load(&p).unwrap();
        keys(&serde_json::to_value(&spec).unwrap(), &mut all);
    }
    let missing: Vec<&String> = all.iter().filter(|k| !names(&readme, k)).collect();
    assert!(
        missing.is_empty(),
        "schema fields the README does not name: {missing:?}"
    );
}
