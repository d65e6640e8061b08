//! Unit tests of the schema tidying and the Markdown rendering.

use super::*;

#[test]
fn optional_keys_are_not_nullable() {
    let s = config_schema();
    let text = s.to_string();
    assert!(!text.contains("\"null\""), "{text}");
    assert!(!text.contains("\"format\""), "{text}");
    assert_eq!(
        s["properties"]["attack"]["allOf"][0]["$ref"],
        "#/definitions/AttackSpec"
    );
}

#[test]
fn theory_gamma_and_m_are_optional_in_a_sweep() {
    let s = sweep_schema();
    let required = &s["definitions"]["Theory"]["required"];
    assert!(required.is_null(), "{required}");
}

#[test]
fn slugs_follow_github() {
    assert_eq!(slug("`[attack.random]`"), "attackrandom");
    assert_eq!(
        slug("`[graph]` kind = \"complete\""),
        "graph-kind--complete"
    );
    assert_eq!(slug("`[[method]]`"), "method");
}

#[test]
fn doc_links_become_code() {
    assert_eq!(
        unlink("drop ([`WmsrVariant::Standard`]) or [`x`](y) and `[a]`"),
        "drop (`WmsrVariant::Standard`) or [`x`](y) and `[a]`"
    );
    assert_eq!(unlink("[`crate::A::b`]"), "`sosh_config::A::b`");
    assert_eq!(without_table_prefix("`[graph]`: the graph"), "The graph");
    assert_eq!(
        without_table_prefix("One `[[axis]]`: x"),
        "One `[[axis]]`: x"
    );
}

#[test]
fn numbers_read_as_toml() {
    assert_eq!(number(10_000_000.0), "10_000_000");
    assert_eq!(number(64.0), "64");
    assert_eq!(number(0.5), "0.5");
    assert_eq!(toml_value(&serde_json::json!(1e-9)), "1e-9");
    assert_eq!(toml_value(&serde_json::json!(1e6)), "1e6");
    assert_eq!(toml_value(&serde_json::json!(0.01)), "0.01");
    assert_eq!(toml_value(&serde_json::json!([150, 199])), "[150, 199]");
}
