//! `docs/equations.md` stays true: every equation, figure and table number cited in a comment
//! of the source has a row there, and every item a row names exists in its file, which cites
//! that number (ranges such as (3.16)-(3.19) count for each number in them).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use regex::Regex;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A cited number, as the page writes it: `(3.16)`, `Figure 2.65`, `Table 3.1`.
fn expand(kind: &str, chapter: u32, from: u32, to: u32) -> Vec<String> {
    (from..=to.max(from))
        .map(|k| match kind {
            "" => format!("({chapter}.{k})"),
            k_ => format!("{} {chapter}.{k}", k_.trim_end_matches('s')),
        })
        .collect()
}

/// Every number cited in `text`'s comments.
fn cites(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let Some(i) = line.find("//") else { continue };
        out.extend(numbers(&line[i..]));
    }
    out
}

/// Every number `text` names, ranges such as `(3.16)-(3.19)` or `Figures 2.15-2.23` one by one.
fn numbers(text: &str) -> BTreeSet<String> {
    let eq = Regex::new(r"\(([1-9])\.(\d+)\)(?:-\(([1-9])\.(\d+)\))?").unwrap();
    let fig = Regex::new(r"(Figures?|Tables?) (\d)\.(\d+)(?:-(\d)\.(\d+))?").unwrap();
    let n = |m: Option<regex::Match>| m.map(|m| m.as_str().parse::<u32>().unwrap());
    let mut out = BTreeSet::new();
    for m in eq.captures_iter(text) {
        let (ch, a) = (n(m.get(1)).unwrap(), n(m.get(2)).unwrap());
        if a == 0 {
            continue; // a number such as (2.0), not an equation
        }
        out.extend(expand("", ch, a, n(m.get(4)).unwrap_or(a)));
    }
    for m in fig.captures_iter(text) {
        let (ch, a) = (n(m.get(2)).unwrap(), n(m.get(3)).unwrap());
        out.extend(expand(&m[1], ch, a, n(m.get(5)).unwrap_or(a)));
    }
    out
}

fn source_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if p.is_dir() {
            // the code, not its tests, builds or fuzz corpora
            if ![
                "target",
                "tests",
                "benches",
                "examples",
                ".git",
                "fuzz",
                "node_modules",
            ]
            .contains(&name.as_str())
            {
                source_files(&p, out);
            }
        } else if name.ends_with(".rs") {
            out.push(p);
        }
    }
}

/// The page's rows: number -> [(file, item)].
fn rows(page: &str) -> BTreeMap<String, Vec<(String, String)>> {
    let mut out = BTreeMap::new();
    for line in page
        .lines()
        .filter(|l| l.starts_with("| (") || l.starts_with("| Fig") || l.starts_with("| Tab"))
    {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (number, place) = (cells[1], cells[3]);
        let mut items = Vec::new();
        for part in place.split(';') {
            let ticks: Vec<&str> = part.split('`').collect();
            // `file` `item`, `item`: odd pieces are in backticks
            let names: Vec<&str> = ticks.iter().skip(1).step_by(2).copied().collect();
            let (file, names) = names.split_first().expect("a file, then its items");
            for n in names {
                items.push((file.to_string(), n.to_string()));
            }
        }
        // a row of a range stands for each number in it
        let each = numbers(number);
        assert!(!each.is_empty(), "not a thesis number: {number}");
        for k in each {
            assert!(
                out.insert(k.clone(), items.clone()).is_none(),
                "{k} has two rows"
            );
        }
    }
    out
}

#[test]
fn every_cited_number_has_a_row_and_every_row_names_real_items_that_cite_it() {
    let page = std::fs::read_to_string(root().join("docs/equations.md")).unwrap();
    let rows = rows(&page);
    assert!(rows.len() > 30, "{} rows", rows.len());
    let mut files = Vec::new();
    for dir in [
        "apps",
        "lab",
        "twin",
        "controller",
        "human-tracker",
        "bridges",
    ] {
        source_files(&root().join(dir), &mut files);
    }
    let mut missing = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for c in cites(&text) {
            if !rows.contains_key(&c) {
                missing.push(format!(
                    "{c} ({})",
                    f.strip_prefix(root()).unwrap().display()
                ));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "cited but not in docs/equations.md: {missing:?}"
    );
    let mut wrong = Vec::new();
    for (number, items) in &rows {
        assert!(!items.is_empty(), "{number}: no item");
        for (file, item) in items {
            let Ok(text) = std::fs::read_to_string(root().join(file)) else {
                wrong.push(format!("{number}: no file {file}"));
                continue;
            };
            let named = text
                .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                .any(|w| w == item);
            if !named {
                wrong.push(format!("{number}: {file} has no `{item}`"));
            }
            if !cites(&text).contains(number) {
                wrong.push(format!("{number}: {file} does not cite it"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "docs/equations.md is out of date: {wrong:#?}"
    );
}

#[test]
fn a_row_of_a_range_stands_for_each_number_in_it() {
    let r = rows("| Figures 2.15-2.23 | the diagonal | `a.rs` `f` |\n| (3.1) | x | `b.rs` `g` |");
    assert_eq!(r.len(), 10);
    assert_eq!(
        r["Figure 2.19"],
        vec![("a.rs".to_string(), "f".to_string())]
    );
    assert_eq!(r["(3.1)"], vec![("b.rs".to_string(), "g".to_string())]);
}

#[test]
fn ranges_count_for_every_number_in_them_and_plain_numbers_do_not_count() {
    let c = cites(
        "x // thesis (3.16)-(3.19) and Figures 2.65-2.67, Table 3.1\nlet a = (2.5); // (2.0)",
    );
    let want: BTreeSet<String> = [
        "(3.16)",
        "(3.17)",
        "(3.18)",
        "(3.19)",
        "Figure 2.65",
        "Figure 2.66",
        "Figure 2.67",
        "Table 3.1",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    assert_eq!(c, want);
}
