//! Experiments and runs: [`Config`] (a parsed, checked experiment config), [`run`] (every
//! method on every trial, with the GIL released) and [`Run`] (its outcomes, turned into the
//! tables `sosh run` writes, or written as its output folder).

use sosh_sim::Validate;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyList;
use sosh_report::export::{Provenance, Staging};
use sosh_report::run::{RunOptions, curves_columns, summary_columns, trials_columns, write_run};
use sosh_report::table;
use sosh_sim::config::TrajectoriesSpec;
use sosh_sim::{Experiment, ExperimentBuilder, ExperimentConfig, Trajectory, TrialOutcome};
use sosh_study::MethodSummary;
use sosh_study::{DetectionStudy, RunResults};

use crate::convert;
use crate::errors;
use crate::rules::{Msg, PyMethod, Shared};

/// A parsed and checked experiment config (the schema of the TOML files).
#[pyclass(frozen, module = "sosh._sosh")]
#[derive(Clone)]
pub struct Config {
    pub inner: ExperimentConfig,
    /// The file it was read from (for `run.json`), if any.
    pub path: Option<PathBuf>,
}

impl Config {
    /// Checks every value as validation does, without calibrating or simulating. An empty
    /// method list is allowed here: methods written in Python are added at run time (a run
    /// without any method is refused then, with the command line's message).
    fn checked(py: Python<'_>, inner: ExperimentConfig, path: Option<PathBuf>) -> PyResult<Self> {
        with_a_method(&inner)
            .check()
            .map_err(|e| errors::config(py, &e))?;
        Ok(Self { inner, path })
    }
}

/// `config` with `kind = "none"` as its method when it has none, for checks that need one.
fn with_a_method(config: &ExperimentConfig) -> std::borrow::Cow<'_, ExperimentConfig> {
    if config.method.is_empty() {
        let mut probe = config.clone();
        probe.method.push(sosh_sim::config::MethodSpec::None);
        std::borrow::Cow::Owned(probe)
    } else {
        std::borrow::Cow::Borrowed(config)
    }
}

#[pymethods]
impl Config {
    /// Parses and checks TOML text.
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        let inner = ExperimentConfig::from_toml_str(text).map_err(|e| errors::config(py, &e))?;
        Self::checked(py, inner, None)
    }

    /// Converts and checks a dict of the TOML schema.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
        let value = convert::to_toml(d, "").map_err(|e| errors::config(py, &e))?;
        let inner = ExperimentConfig::from_value(value).map_err(|e| errors::config(py, &e))?;
        Self::checked(py, inner, None)
    }

    /// Reads, parses and checks a config file (paths inside it relative to it).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = ExperimentConfig::load(&path).map_err(|e| errors::config(py, &e))?;
        Self::checked(py, inner, Some(path))
    }

    /// The paper's experiment config, compiled in.
    #[staticmethod]
    fn paper(py: Python<'_>) -> PyResult<Self> {
        let inner = ExperimentConfig::from_toml_str(sosh_cli::PAPER_CONFIG)
            .map_err(|e| errors::config(py, &e))?;
        Ok(Self {
            inner,
            path: Some(PathBuf::from("configs/paper.toml (compiled in)")),
        })
    }

    /// The config as a dict of plain Python values.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let value = toml::Value::try_from(&self.inner)
            .map_err(|e| PyRuntimeError::new_err(format!("serializing the config: {e}")))?;
        convert::from_toml(py, &value)
    }

    /// The config as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner)
            .map_err(|e| PyRuntimeError::new_err(format!("serializing the config: {e}")))
    }

    /// The warnings validation gives (e.g. a graph that is not connected).
    fn warnings(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        with_a_method(&self.inner)
            .check()
            .map_err(|e| errors::config(py, &e))
    }

    /// The names of the config's methods, in table order.
    fn method_names(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        if self.inner.method.is_empty() {
            return Ok(Vec::new());
        }
        let exp = self
            .inner
            .clone()
            .validate()
            .map_err(|e| errors::config(py, &e))?;
        Ok(exp.methods.iter().map(|m| m.name()).collect())
    }

    /// The file the config was read from.
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        self.path.clone()
    }
}

/// The paper's Table I (`paper_table`): the compiled-in one for `"builtin"`, else a file.
fn load_paper(py: Python<'_>, which: Option<&str>) -> PyResult<Option<BTreeMap<String, [f64; 4]>>> {
    let table = match which {
        None => return Ok(None),
        Some("builtin") => table::parse_paper_table(table::PAPER_TABLE),
        Some(path) => table::load_paper_table(Path::new(path)),
    };
    table.map(Some).map_err(|e| errors::anyhow(py, &e))
}

/// Runs `work` on a thread of its own while this thread waits without the GIL, taking it
/// back to run the calls of Python rules (sent by the workers: NumPy is fastest, and Ctrl-C
/// arrives, on this thread), and every 100 ms to check for signals (Ctrl-C stops the run
/// through `shared.stop`) and to call `progress(done)`. Returns the interrupt, else the first
/// error a Python rule raised, else `work`'s result.
pub fn detached<T: Send>(
    py: Python<'_>,
    shared: &Shared,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel::<Msg>();
    shared.set_executor(Some(tx.clone()));
    let result = std::thread::scope(|s| {
        let handle = s.spawn(move || {
            let out = work();
            let _ = tx.send(Msg::Done);
            out
        });
        let mut rx = rx;
        let mut interrupt: Option<PyErr> = None;
        let mut shown = usize::MAX;
        let mut last = Instant::now();
        let tick = Duration::from_millis(100);
        loop {
            let (got, back) = py.detach(move || (rx.recv_timeout(tick), rx));
            rx = back;
            match got {
                Ok(Msg::Job(job)) => job(py),
                Ok(Msg::Done) | Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            if interrupt.is_none()
                && let Err(e) = py.check_signals()
            {
                shared.fail(PyKeyboardInterrupt::new_err("stopping"));
                interrupt = Some(e);
            }
            let done = shared.done.load(std::sync::atomic::Ordering::Relaxed);
            if let Some(p) = progress
                && done != shown
                && last.elapsed() >= tick
            {
                shown = done;
                last = Instant::now();
                // A failing display stops the run like a failing rule (the workers may be
                // waiting on this thread: it must not return before they finish).
                if let Err(e) = p.call1((done,)) {
                    shared.fail(e);
                }
            }
        }
        let joined = py.detach(|| handle.join());
        if let Some(p) = progress {
            p.call1((shared.done.load(std::sync::atomic::Ordering::Relaxed),))?;
        }
        if let Some(e) = interrupt {
            shared.take_error();
            return Err(e);
        }
        if let Some(e) = shared.take_error() {
            return Err(e);
        }
        joined.map_err(|panic| {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown".into());
            PyRuntimeError::new_err(format!("sosh panicked: {what}"))
        })
    });
    shared.set_executor(None);
    result
}

/// `f` on a rayon pool of `threads` threads, or on the global pool.
fn on_pool<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> anyhow::Result<T> {
    match threads {
        None => Ok(f()),
        Some(t) => {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
            Ok(pool.install(f))
        }
    }
}

/// One Python rule of a run: `(name, oracle, rule)`.
type RuleArg = (String, bool, Py<PyAny>);

/// The outcomes of a run, kept for its tables and its output folder.
#[pyclass(frozen, module = "sosh._sosh")]
pub struct Run {
    exp: Experiment,
    outcomes: Vec<TrialOutcome>,
    summaries: Vec<MethodSummary>,
    trajectories: Option<Vec<Trajectory>>,
    paper: Option<BTreeMap<String, [f64; 4]>>,
    label: PathBuf,
    no_trajectories: bool,
    threads: Option<usize>,
    shared: Arc<Shared>,
    timings: Vec<(&'static str, f64)>,
}

/// Runs every method of `config` (and the Python `rules`) on every trial.
#[pyfunction]
#[pyo3(signature = (config, rules, *, trials=None, seed=None, trajectories=false, threads=None, progress=None, paper_table=None))]
#[allow(clippy::too_many_arguments)]
pub fn run(
    py: Python<'_>,
    config: &Config,
    rules: Vec<RuleArg>,
    trials: Option<usize>,
    seed: Option<u64>,
    trajectories: bool,
    threads: Option<usize>,
    progress: Option<Bound<'_, PyAny>>,
    paper_table: Option<String>,
) -> PyResult<Run> {
    let t0 = Instant::now();
    let mut cfg = config.inner.clone();
    if let Some(t) = trials {
        cfg.trials = t;
    }
    if let Some(s) = seed {
        cfg.seed = s;
    }
    if !trajectories {
        cfg.trajectories = None;
    } else if cfg.trajectories.is_none() {
        cfg.trajectories = Some(TrajectoriesSpec {
            stride: 1,
            trials: vec![0],
        });
    }
    let paper = load_paper(py, paper_table.as_deref())?;
    let shared = Arc::new(Shared::default());
    let mut builder = ExperimentBuilder::from_config(cfg);
    for (name, oracle, rule) in rules {
        builder = builder.custom_method(PyMethod::new(name, oracle, rule, shared.clone()));
    }
    let label = config
        .path
        .clone()
        .unwrap_or_else(|| PathBuf::from("<python>"));
    let work = || -> anyhow::Result<_> {
        // Building calibrates inline thresholds (simulations) and reads a thresholds file.
        let exp = builder.build()?;
        let t_validate = t0.elapsed().as_secs_f64();
        let (outcomes, summaries, trajs) = on_pool(threads, || {
            let outcomes = sosh_sim::run_all_until(
                &exp,
                &|| {
                    shared
                        .done
                        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                },
                &shared.stop,
            )?;
            let summaries = sosh_study::summarize(&exp, &outcomes);
            let trajs = exp.trajectories.as_ref().map(|rec| {
                let mut out = Vec::new();
                for &trial in &rec.trials {
                    for method in 0..exp.methods.len() {
                        out.push(sosh_sim::record_trajectory(&exp, method, trial, rec.stride));
                    }
                }
                out
            });
            Some((outcomes, summaries, trajs))
        })?
        .ok_or_else(|| anyhow::anyhow!("interrupted"))?;
        let t_simulate = t0.elapsed().as_secs_f64() - t_validate;
        Ok((exp, outcomes, summaries, trajs, t_validate, t_simulate))
    };
    let result = detached(py, &shared, progress.as_ref(), work)?;
    let (exp, outcomes, summaries, trajs, t_validate, t_simulate) =
        result.map_err(|e| errors::anyhow(py, &e))?;
    Ok(Run {
        exp,
        outcomes,
        summaries,
        trajectories: trajs,
        paper,
        label,
        no_trajectories: !trajectories,
        threads,
        shared,
        timings: vec![("validate", t_validate), ("simulate", t_simulate)],
    })
}

#[pymethods]
impl Run {
    /// Columns of `curves.parquet`.
    fn curves<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        convert::columns(py, &curves_columns(&self.exp, &self.outcomes))
    }

    /// Columns of `trials.parquet`.
    fn trials<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        convert::columns(
            py,
            &trials_columns(&self.exp, &self.outcomes, &self.summaries),
        )
    }

    /// Columns of `summary.parquet`.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        convert::columns(
            py,
            &summary_columns(&self.exp, &self.summaries, self.paper.as_ref()),
        )
    }

    /// Columns of `trajectories.parquet`, or `None` when none were recorded.
    fn trajectories<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyList>>> {
        let Some(trajs) = &self.trajectories else {
            return Ok(None);
        };
        let names = self.method_names();
        convert::columns(py, &sosh_report::trajectory::table_columns(&names, trajs)).map(Some)
    }

    /// Table I as Markdown (`table.md`).
    fn table(&self, py: Python<'_>) -> PyResult<String> {
        table::render_table(&self.exp, &self.summaries, self.paper.as_ref())
            .map_err(|e| errors::anyhow(py, &e))
    }

    /// Method names in table order.
    fn method_names(&self) -> Vec<String> {
        self.exp.methods.iter().map(|m| m.name()).collect()
    }

    /// The resolved config (`config.toml` of the output folder).
    fn config_toml(&self) -> PyResult<String> {
        toml::to_string(&self.exp.config)
            .map_err(|e| PyRuntimeError::new_err(format!("serializing the config: {e}")))
    }

    /// Warnings of the experiment's validation.
    fn warnings(&self) -> Vec<String> {
        self.exp.warnings.clone()
    }

    /// Writes the detection study's files into `dir` (an existing scratch folder); whether
    /// the experiment has one.
    fn detection(&self, py: Python<'_>, dir: PathBuf) -> PyResult<bool> {
        self.shared.reset();
        let written = detached(py, &self.shared, None, || {
            on_pool(self.threads, || -> anyhow::Result<bool> {
                let Some(study) = DetectionStudy::run(&self.exp, &self.outcomes, &|_| {})? else {
                    return Ok(false);
                };
                sosh_report::detection::write_outputs(&self.exp, &study, &dir)?;
                Ok(true)
            })
        })?;
        written.and_then(|r| r).map_err(|e| errors::anyhow(py, &e))
    }

    /// Writes the output folder `sosh run` writes into `dir`, staged: nothing of it appears
    /// unless it is complete. Returns the files written.
    #[pyo3(signature = (dir, force=false))]
    fn write(&self, py: Python<'_>, dir: PathBuf, force: bool) -> PyResult<Vec<PathBuf>> {
        self.shared.reset();
        let config_toml = self.config_toml()?;
        let mut inputs: Vec<PathBuf> = Vec::new();
        if self.label.exists() {
            inputs.push(self.label.clone());
        }
        if let Some(det) = self
            .exp
            .config
            .detection
            .as_ref()
            .filter(|d| d.thresholds != "inline")
        {
            inputs.push(PathBuf::from(&det.thresholds));
        }
        let shared = self.shared.clone();
        let work = || -> anyhow::Result<Option<Vec<PathBuf>>> {
            let t0 = Instant::now();
            let read: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
            let staging = Staging::create_for(&dir, force, &read)?;
            on_pool(self.threads, || -> anyhow::Result<_> {
                let results =
                    RunResults::of(&self.exp, self.outcomes.clone(), !self.no_trajectories)?;
                let options = RunOptions {
                    paper: self.paper.as_ref(),
                };
                write_run(staging.dir(), &self.exp, &results, options)
            })??;
            let mut provenance = Provenance::run(
                config_toml.clone(),
                &self.label,
                self.exp.config.seed,
                self.exp.config.trials,
            );
            provenance.extra.push((
                "no_trajectories",
                serde_json::Value::from(self.no_trajectories),
            ));
            let mut timings = self.timings.clone();
            timings.push(("write", t0.elapsed().as_secs_f64()));
            provenance.timings = timings;
            provenance.write(staging.dir())?;
            if shared.stopped() {
                // Interrupted: dropping the staging folder removes everything written.
                return Ok(None);
            }
            Ok(Some(staging.commit()?))
        };
        match detached(py, &self.shared, None, work)? {
            Ok(Some(files)) => Ok(files),
            Ok(None) => Err(PyKeyboardInterrupt::new_err(
                "interrupted: no output written",
            )),
            Err(e) => Err(errors::anyhow(py, &e)),
        }
    }
}
