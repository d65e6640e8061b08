//! Unit tests of sweep files, axes, overrides and plans.

use super::*;
use crate::spec::MAX_LABEL_CHARS;

#[test]
fn paths_in_a_sweep_file_are_relative_to_it() {
    use std::path::{Path, PathBuf};
    let at = |file: &str, written: &str| SweepFile::resolve_path(Path::new(file), written);
    assert_eq!(
        at("configs/sweep_kappa.toml", "../results/sweep_kappa"),
        PathBuf::from("results/sweep_kappa")
    );
    assert_eq!(
        at("configs/sweep_kappa.toml", "sweep_base.toml"),
        PathBuf::from("configs/sweep_base.toml")
    );
    assert_eq!(at("a/b/s.toml", "./../../x"), PathBuf::from("x"));
    assert_eq!(at("s.toml", "../x"), PathBuf::from("../x"));
    assert_eq!(at("s.toml", "."), PathBuf::from("."));
    assert_eq!(at("/cfg/s.toml", "/abs/out"), PathBuf::from("/abs/out"));
    assert_eq!(at("/cfg/s.toml", "../out"), PathBuf::from("/out"));
    let file = SweepFile::parse(
        "base = \"b.toml\"\noutput = \"../results/o\"\n[[axis]]\npath = \"dt\"\nvalues = [0.1]\n",
    )
    .unwrap();
    assert_eq!(
        file.output_path(Path::new("configs/s.toml")),
        Some(PathBuf::from("results/o"))
    );
}

#[test]
fn sweep_file_errors_name_the_key_path_or_line() {
    let axis = "base = \"b.toml\"\n[[axis]]\npath = \"dt\"\nvalues = [0.1]\n";
    let e = SweepFile::parse(&format!("{axis}[[axis]]\npath = \"seed\"\nbogus = 1\n")).unwrap_err();
    assert_eq!(e.key, "axis[1].bogus", "{e}");
    let e = SweepFile::parse(&format!("{axis}[[axis]]\npath = 3\n")).unwrap_err();
    assert_eq!(e.key, "axis[1].path", "{e}");
    let e = SweepFile::parse(&format!("{axis}output = 1\n")).unwrap_err();
    assert_eq!(e.key, "axis[0].output", "{e}");
    let e = SweepFile::parse(&format!("{axis}path = \"x\"\n")).unwrap_err();
    assert!(
        e.message().starts_with("line 5, column 1: duplicate key"),
        "{e}"
    );
    let e = SweepFile::parse("[[axis]]\npath = \"dt\"\n").unwrap_err();
    assert_eq!(e.to_string(), "sweep file: missing field \"base\"");
}

fn doc() -> toml::Value {
    toml::from_str::<toml::Table>(
        "dt = 0.05\n[graph]\nkind = \"complete\"\nn = 5\n[[method]]\nkind = \"x\"\ngamma = 0.3\n",
    )
    .map(toml::Value::Table)
    .unwrap()
}

fn axis(text: &str) -> Result<Axis, SweepError> {
    let spec: AxisSpec = toml::from_str(text).unwrap();
    expand_axis(0, spec)
}

#[test]
fn set_dotted_replaces_nested_and_indexed_values() {
    let mut d = doc();
    set_dotted(&mut d, "graph.n", toml::Value::Integer(7)).unwrap();
    set_dotted(&mut d, "method.0.gamma", toml::Value::Float(0.9)).unwrap();
    set_dotted(&mut d, "dt", toml::Value::Integer(1)).unwrap();
    assert_eq!(d["graph"]["n"].as_integer(), Some(7));
    assert_eq!(d["method"][0]["gamma"].as_float(), Some(0.9));
    assert_eq!(d["dt"].as_integer(), Some(1));
}

#[test]
fn set_dotted_names_the_key_on_bad_input() {
    let mut d = doc();
    let e =
        |d: &mut toml::Value, p: &str, v: toml::Value| set_dotted(d, p, v).unwrap_err().to_string();
    assert_eq!(
        e(&mut d, "grph.n", toml::Value::Integer(7)),
        "grph: unknown key"
    );
    assert_eq!(
        e(&mut d, "dt", toml::Value::String("x".into())),
        "dt: expected float, got string"
    );
    let m = e(&mut d, "method.3.gamma", toml::Value::Float(1.0));
    assert!(m.starts_with("method.3: index 3 out of range"), "{m}");
    assert_eq!(
        e(&mut d, "dt.x", toml::Value::Float(1.0)),
        "dt.x: cannot index into a float"
    );
}

#[test]
fn product_is_deterministic_first_axis_outermost() {
    let a = axis("path = \"a\"\nvalues = [1, 2]").unwrap();
    let b = axis("paths = [\"b\", \"c\"]\nvalues = [[10, 11], [20, 21], [30, 31]]\nlabels = [\"x\", \"y\", \"z\"]").unwrap();
    let pts = product(&[a, b]);
    assert_eq!(pts.len(), 6);
    let g = |p: &Point, k: usize| p.assignments[k].1.as_integer().unwrap();
    assert_eq!((g(&pts[0], 0), g(&pts[0], 1), g(&pts[0], 2)), (1, 10, 11));
    assert_eq!((g(&pts[1], 0), g(&pts[1], 1)), (1, 20));
    assert_eq!((g(&pts[3], 0), g(&pts[3], 1)), (2, 10));
    assert_eq!(pts[4].labels, vec!["y".to_string()]);
    assert_eq!(pts[4].picks, vec![1, 1]);
}

#[test]
fn ranges_expand_endpoints_and_steps() {
    let ax = axis("path = \"g\"\nrange = { start = 0.0, stop = 1.0, num = 11 }").unwrap();
    assert_eq!(ax.values.len(), 11);
    assert_eq!(ax.values[1][0].as_float(), Some(0.1));
    assert_eq!(ax.values[10][0].as_float(), Some(1.0));
    let ax = axis("path = \"n\"\nrange = { start = 5, stop = 20, step = 5 }").unwrap();
    let v: Vec<i64> = ax
        .values
        .iter()
        .map(|v| v[0].as_integer().unwrap())
        .collect();
    assert_eq!(v, [5, 10, 15, 20]);
    // The stop is included only when the step reaches it.
    let ax = axis("path = \"n\"\nrange = { start = 10, stop = 1, step = -4 }").unwrap();
    let v: Vec<i64> = ax
        .values
        .iter()
        .map(|v| v[0].as_integer().unwrap())
        .collect();
    assert_eq!(v, [10, 6, 2]);
    let ax = axis("path = \"b\"\nlogspace = { start = 0.01, stop = 100.0, num = 5 }").unwrap();
    let v: Vec<f64> = ax.values.iter().map(|v| v[0].as_float().unwrap()).collect();
    assert_eq!(v, [0.01, 0.1, 1.0, 10.0, 100.0]);
    // A generated value goes to every zipped path.
    let ax = axis("paths = [\"a.0\", \"a.1\"]\nlogspace = { start = 1.0, stop = 4.0, num = 3 }")
        .unwrap();
    assert_eq!(ax.values[1], vec![toml::Value::Float(2.0); 2]);
}

#[test]
fn bad_axes_name_their_key() {
    let e = |t: &str| axis(t).unwrap_err().to_string();
    assert!(
        e("path = \"n\"\nrange = { start = 1.5, stop = 4, step = 1 }")
            .starts_with("axis[0].range: an integer range")
    );
    assert!(
        e("path = \"n\"\nrange = { start = 1, stop = 4, step = -1 }").contains("does not lead")
    );
    assert!(e("path = \"n\"\nrange = { start = 1, stop = 4 }").contains("num"));
    assert!(
        e("path = \"b\"\nlogspace = { start = 0.0, stop = 1.0, num = 3 }")
            .starts_with("axis[0].logspace: needs finite start, stop > 0")
    );
    assert!(
        e("path = \"b\"\nvalues = [1]\nlogspace = { start = 1.0, stop = 2.0, num = 3 }")
            .contains("exactly one of values, range or logspace")
    );
    assert!(e("path = \"b\"\nvalues = [1, 2]\nlabels = [\"a\"]").starts_with("axis[0].labels"));
    let long = "x".repeat(MAX_LABEL_CHARS + 1);
    let two =
        |a: &str, b: &str| format!("path = \"b\"\nvalues = [1, 2]\nlabels = [\"{a}\", \"{b}\"]");
    assert!(e(&two("a", &long)).starts_with("axis[0].labels[1]: is 101 characters long"));
    assert!(e(&two("a", "a")).starts_with("axis[0].labels[1]: \"a\" is used twice"));
    assert!(e(&two(" ", "a")).starts_with("axis[0].labels[0]"));
    assert!(e("paths = [\"a\", \"b\"]\nvalues = [[1]]").starts_with("axis[0].values[0]"));
    let ax = axis("paths = [\"a\", \"b\"]\nvalues = [1, [2, 3]]").unwrap();
    assert_eq!(ax.values[0], vec![toml::Value::Integer(1); 2]);
    assert_eq!(ax.values[1][1], toml::Value::Integer(3));
    let twice = vec![
        toml::from_str::<AxisSpec>("path = \"a\"\nvalues = [1]").unwrap(),
        toml::from_str::<AxisSpec>("paths = [\"b\", \"a\"]\nvalues = [[1, 2]]").unwrap(),
    ];
    assert_eq!(
        expand_axes(twice).unwrap_err().to_string(),
        "axis: path \"a\" is swept twice"
    );
}

#[test]
fn extreme_ranges_are_refused_without_overflow() {
    let e = |t: &str| axis(t).unwrap_err().to_string();
    let m = e(
        "path = \"n\"\nrange = { start = -9223372036854775808, stop = 9223372036854775807, step = 1 }",
    );
    assert!(
        m.starts_with("axis[0].range: 18446744073709551616 values, at most"),
        "{m}"
    );
    let m = e(
        "path = \"n\"\nrange = { start = 9223372036854775807, stop = -9223372036854775808, step = 1 }",
    );
    assert!(m.contains("does not lead"), "{m}");
    // A step beyond half the i64 range: three values, computed without overflow.
    let ax = axis("path = \"n\"\nrange = { start = -4611686018427387904, stop = 4611686018427387904, step = 4611686018427387904 }").unwrap();
    let v: Vec<i64> = ax
        .values
        .iter()
        .map(|v| v[0].as_integer().unwrap())
        .collect();
    assert_eq!(v, [-4611686018427387904, 0, 4611686018427387904]);
    // Axes whose product is too large are refused before any is expanded.
    let specs: Vec<AxisSpec> = (0..8)
        .map(|i| {
            toml::from_str(&format!(
                "path = \"a{i}\"\nrange = {{ start = 0.0, stop = 1.0, num = 10000 }}"
            ))
            .unwrap()
        })
        .collect();
    let m = expand_axes(specs).unwrap_err().to_string();
    assert!(m.starts_with("axis: the product has more than"), "{m}");
    // Many labels are checked in linear time.
    let labels: Vec<String> = (0..200_000).map(|i| format!("\"l{i}\"")).collect();
    let values = vec!["1"; 200_000].join(", ");
    let ax = axis(&format!(
        "path = \"b\"\nvalues = [{values}]\nlabels = [{}]",
        labels.join(", ")
    ))
    .unwrap();
    assert_eq!(ax.values.len(), 200_000);
}

#[test]
fn sweep_messages_are_one_short_line() {
    let long = format!("a\\n{}", "b".repeat(100_000));
    let e = axis(&format!(
        "path = \"b\"\nvalues = [1, 2]\nlabels = [\"{long}\", \"c\"]"
    ))
    .unwrap_err();
    let m = e.to_string();
    assert!(!m.contains('\n') && m.chars().count() <= 400, "{m}");
    let mut d = doc();
    let path = format!("{}.x", "p".repeat(100_000));
    let m = set_dotted(&mut d, &path, toml::Value::Integer(1))
        .unwrap_err()
        .to_string();
    assert!(
        m.chars().count() <= 400 && m.ends_with("unknown key"),
        "{m}"
    );
}

#[test]
fn plans_beyond_the_memory_limit_are_refused_before_any_point_is_built() {
    let base: toml::Table = toml::from_str(&format!(
        "dt = 0.05\nedges = [{}]\n",
        vec!["[0, 1]"; 100_000].join(", ")
    ))
    .unwrap();
    let file = SweepFile::parse(
        "base = \"b.toml\"\n[[axis]]\npath = \"dt\"\nrange = { start = 0.01, stop = 0.1, num = 1000000 }\n",
    )
    .unwrap();
    let e = Plan::new(&file, &base).unwrap_err();
    assert_eq!(e.key, "axis", "{e}");
    assert!(
        e.message().starts_with("1000000 points of a base of"),
        "{e}"
    );
}

#[test]
fn shorter_paths_are_written_first() {
    let whole = axis("path = \"graph.n\"\nvalues = [9]").unwrap();
    let table = axis("path = \"graph\"\nvalues = [{ kind = \"cycle\", n = 4 }]").unwrap();
    let p = &product(&[whole, table])[0];
    let d = point_document(&doc(), p).unwrap();
    assert_eq!(d["graph"]["kind"].as_str(), Some("cycle"));
    assert_eq!(d["graph"]["n"].as_integer(), Some(9));
}
