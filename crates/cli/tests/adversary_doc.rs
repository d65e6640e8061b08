//! docs/adversary.md quotes results/adversary/detection.md: every quoted table row is a row
//! of the scenario it names, so the page changes when the committed results do.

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
fn the_adversary_page_quotes_the_committed_results() {
    let doc = read("docs/adversary.md");
    let md = read("results/adversary/detection.md");
    let mut quoted = 0;
    for block in doc
        .split("<!-- quoted: results/adversary/detection.md, ")
        .skip(1)
    {
        let (scenario, body) = block.split_once(" -->\n").expect("a marker line");
        let rows = scenario_rows(&md, scenario);
        for line in body.lines().take_while(|l| l.starts_with('|')) {
            assert!(
                rows.contains(&line),
                "{scenario}: {line} is not in detection.md"
            );
            quoted += 1;
        }
    }
    assert!(quoted > 50, "only {quoted} rows quoted");
}
