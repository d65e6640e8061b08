//! docs/adversary.md and docs/models.md quote committed results: every table row under a `<!-- quoted: FILE -->`
//! marker is a line of FILE (for a detection.md, `FILE, SCENARIO`: a row of that scenario),
//! so the page changes when the committed results do.

use std::path::Path;

fn read(rel: &str) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    std::fs::read_to_string(root.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The rows of `### <scenario>` in a detection.md.
fn scenario_rows<'a>(md: &'a str, scenario: &str) -> Vec<&'a str> {
    let head = format!("### {scenario}\n");
    let at = md
        .find(&head)
        .unwrap_or_else(|| panic!("no scenario {scenario}"))
        + head.len();
    let rest = &md[at..];
    let end = rest.find("\n### ").unwrap_or(rest.len());
    rest[..end].lines().filter(|l| l.starts_with('|')).collect()
}

#[test]
fn the_adversary_and_models_pages_quote_the_committed_results() {
    for (page, at_least) in [("docs/adversary.md", 60), ("docs/models.md", 15)] {
        check_quotes(page, at_least);
    }
}

fn check_quotes(page: &str, at_least: usize) {
    let doc = read(page);
    let mut quoted = 0;
    for block in doc.split("<!-- quoted: ").skip(1) {
        let (what, body) = block.split_once(" -->\n").expect("a marker line");
        let (file, scenario) = match what.split_once(", ") {
            Some((f, s)) => (f, Some(s)),
            None => (what, None),
        };
        let text = read(file);
        let rows: Vec<&str> = match scenario {
            Some(s) => scenario_rows(&text, s),
            None => text.lines().collect(),
        };
        for line in body.lines().take_while(|l| l.starts_with('|')) {
            assert!(rows.contains(&line), "{page}, {what}: {line} is not there");
            quoted += 1;
        }
    }
    assert!(quoted > at_least, "{page}: only {quoted} rows quoted");
}
