//! Readers of the committed results the claims are checked against: parquet columns, sweep
//! summaries, TOML values and the detection table.

use std::path::{Path, PathBuf};

use polars::prelude::{DataFrame, DataType};
use sosh_report::export::read_parquet;

/// The checkout checked: this one, or `SOSH_CLAIMS_ROOT` (a copy with a changed value, to see
/// which claims fail).
pub(crate) fn root() -> PathBuf {
    match std::env::var_os("SOSH_CLAIMS_ROOT") {
        Some(r) => PathBuf::from(r),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."),
    }
}

pub(crate) fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

pub(crate) fn parquet(rel: &str) -> DataFrame {
    read_parquet(&root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e:#}"))
}

pub(crate) fn f64s(df: &DataFrame, col: &str) -> Vec<Option<f64>> {
    let c = df
        .column(col)
        .unwrap_or_else(|e| panic!("{col}: {e}"))
        .cast(&DataType::Float64)
        .unwrap();
    c.f64().unwrap().iter().collect()
}

pub(crate) fn strs(df: &DataFrame, col: &str) -> Vec<String> {
    let c = df
        .column(col)
        .unwrap_or_else(|e| panic!("{col}: {e}"))
        .cast(&DataType::String)
        .unwrap();
    c.str()
        .unwrap()
        .iter()
        .map(|s| s.unwrap_or_default().to_string())
        .collect()
}

/// One row of a sweep's summary.parquet.
#[derive(Debug, Clone)]
pub(crate) struct Row {
    pub(crate) x: f64,
    pub(crate) group: String,
    pub(crate) method: String,
    pub(crate) oracle: bool,
    pub(crate) metric: String,
    pub(crate) value: f64,
    pub(crate) low: f64,
    pub(crate) high: f64,
    pub(crate) n: f64,
}

/// A committed sweep's summary.parquet, by first-axis value `x` and second-axis `group`.
pub(crate) struct Sweep {
    pub(crate) name: &'static str,
    pub(crate) rows: Vec<Row>,
}

impl Sweep {
    pub(crate) fn load(name: &'static str, x: &str, group: &str) -> Sweep {
        let df = parquet(&format!("results/{name}/summary.parquet"));
        let xs = f64s(&df, x);
        let groups = strs(&df, group);
        let methods = strs(&df, "method");
        let oracle = strs(&df, "oracle");
        let metrics = strs(&df, "metric");
        let nan = |v: Vec<Option<f64>>| -> Vec<f64> {
            v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()
        };
        let (value, low, high, n) = (
            nan(f64s(&df, "value")),
            nan(f64s(&df, "low")),
            nan(f64s(&df, "high")),
            nan(f64s(&df, "n")),
        );
        // Parquet holds no infinity: a T1 without a value but with trials is "never".
        let never = |i: usize| metrics[i] == "T1" && value[i].is_nan() && n[i] > 0.0;
        let rows = (0..df.height())
            .map(|i| Row {
                x: xs[i].unwrap(),
                group: groups[i].clone(),
                method: methods[i].clone(),
                oracle: oracle[i] == "true",
                metric: metrics[i].clone(),
                value: if never(i) { f64::INFINITY } else { value[i] },
                low: low[i],
                high: high[i],
                n: n[i],
            })
            .collect();
        Sweep { name, rows }
    }

    pub(crate) fn gamma_m() -> Sweep {
        Sweep::load("sweep_gamma_m", "method.3.gamma", "method.3.m")
    }

    pub(crate) fn kappa() -> Sweep {
        Sweep::load("sweep_kappa", "detection.kappa", "axis1_label")
    }

    pub(crate) fn attack_n() -> Sweep {
        Sweep::load("sweep_attack_n", "attack.vector.0", "axis1_label")
    }

    pub(crate) fn row(&self, metric: &str, group: &str, method: &str, x: f64) -> &Row {
        self.rows
            .iter()
            .find(|r| r.metric == metric && r.group == group && r.method == method && close(r.x, x))
            .unwrap_or_else(|| panic!("{}: no {metric} of {method} at {group}, {x}", self.name))
    }

    pub(crate) fn v(&self, metric: &str, group: &str, method: &str, x: f64) -> f64 {
        self.row(metric, group, method, x).value
    }

    pub(crate) fn rows_of<'a>(&'a self, metric: &'a str) -> impl Iterator<Item = &'a Row> + 'a {
        self.rows.iter().filter(move |r| r.metric == metric)
    }

    pub(crate) fn xs(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.rows.iter().map(|r| r.x).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    }

    pub(crate) fn groups(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for r in &self.rows {
            if !v.contains(&r.group) {
                v.push(r.group.clone());
            }
        }
        v
    }

    pub(crate) fn methods(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for r in &self.rows {
            if !v.contains(&r.method) {
                v.push(r.method.clone());
            }
        }
        v
    }
}

pub(crate) fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// Equal values, NaN equal to NaN (the same trials give the same bits).
pub(crate) fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

/// Whether `method` is among the best of `metric` at one point by summary.md's rule: the
/// non-oracle with the lowest finite value, and every non-oracle whose interval overlaps its
/// interval.
pub(crate) fn ties_with_best(s: &Sweep, metric: &str, group: &str, x: f64, method: &str) -> bool {
    let rows: Vec<&Row> = s
        .rows_of(metric)
        .filter(|r| r.group == group && close(r.x, x) && !r.oracle && r.value.is_finite())
        .collect();
    let best = rows
        .iter()
        .min_by(|a, b| a.value.total_cmp(&b.value))
        .expect("a finite value");
    rows.iter().any(|r| {
        r.method == method
            && (r.method == best.method
                || best.high >= r.low
                || best.high.is_nan()
                || r.low.is_nan())
    })
}

pub(crate) fn toml_file(rel: &str) -> toml::Table {
    read(rel).parse().unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The value at a dotted path (`detection.kappa`, `method.3.gamma`).
pub(crate) fn at<'a>(t: &'a toml::Table, path: &str) -> &'a toml::Value {
    let mut parts = path.split('.');
    let first = parts.next().unwrap();
    let mut v = t
        .get(first)
        .unwrap_or_else(|| panic!("no {first} in {path}"));
    for p in parts {
        v = match v {
            toml::Value::Table(t) => t.get(p),
            toml::Value::Array(a) => p.parse::<usize>().ok().and_then(|i| a.get(i)),
            _ => None,
        }
        .unwrap_or_else(|| panic!("no {path}"));
    }
    v
}

pub(crate) fn num(v: &toml::Value) -> f64 {
    match v {
        toml::Value::Integer(i) => *i as f64,
        toml::Value::Float(x) => *x,
        other => panic!("not a number: {other}"),
    }
}

pub(crate) fn nums(v: &toml::Value) -> Vec<f64> {
    v.as_array().expect("an array").iter().map(num).collect()
}

/// A committed sweep's plan, from the `sweep.toml` and `base.toml` beside its results.
pub(crate) fn plan(name: &str) -> sosh_config::sweep::Plan {
    let file = sosh_config::sweep::SweepFile::parse(&read(&format!("results/{name}/sweep.toml")))
        .expect("sweep.toml");
    sosh_config::sweep::Plan::new(&file, &toml_file(&format!("results/{name}/base.toml")))
        .expect("plan")
}

pub(crate) fn axis_values(plan: &sosh_config::sweep::Plan, axis: usize) -> Vec<f64> {
    plan.axes[axis].values.iter().map(|v| num(&v[0])).collect()
}

pub(crate) fn assert_close_all(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(close(*g, *w), "{what}: {got:?} against {want:?}");
    }
}

/// results/detect/detection.parquet by (scenario, method).
pub(crate) struct Detection {
    pub(crate) df: DataFrame,
    pub(crate) scenario: Vec<String>,
    pub(crate) method: Vec<String>,
}

impl Detection {
    pub(crate) fn load() -> Detection {
        let df = parquet("results/detect/detection.parquet");
        Detection {
            scenario: strs(&df, "scenario"),
            method: strs(&df, "method"),
            df,
        }
    }

    pub(crate) fn get(&self, scenario: &str, method: &str, col: &str) -> f64 {
        let i = (0..self.df.height())
            .find(|&i| self.scenario[i] == scenario && self.method[i] == method)
            .unwrap_or_else(|| panic!("no {scenario} {method}"));
        f64s(&self.df, col)[i].unwrap_or(f64::NAN)
    }

    pub(crate) fn scenarios(&self) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for s in &self.scenario {
            if !v.contains(s) {
                v.push(s.clone());
            }
        }
        v
    }
}
