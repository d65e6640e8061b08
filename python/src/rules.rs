//! Methods written in Python: a [`Mitigation`] whose step rule calls a `sosh.Rule` object once
//! per step with NumPy arrays of the whole step, and the state a run shares with them (the
//! stop flag, the first error a rule raised, the count of finished trials).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc};

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::intern;
use pyo3::prelude::*;
use sosh_mitigate::{
    AgentContext, AgentRule, Arrival, LocalStepRule, Mitigation, OracleStepRule, StepContext,
    StepRule, StepView, Truth,
};

/// Work for the thread that called into the module (the Python main thread, usually):
/// Python rules run there, where NumPy runs at full speed and Ctrl-C reaches them.
pub type Job = Box<dyn FnOnce(Python<'_>) + Send>;

/// What the waiting thread receives from the workers.
pub enum Msg {
    /// Run this with the GIL held.
    Job(Job),
    /// The work is finished.
    Done,
}

/// What a run's worker threads, its Python rules and the waiting main thread share.
#[derive(Debug, Default)]
pub struct Shared {
    /// Set by an interrupt or a failed rule: the run stops.
    pub stop: AtomicBool,
    /// Finished trials, for the progress display.
    pub done: AtomicUsize,
    error: Mutex<Option<PyErr>>,
    executor: Mutex<Option<mpsc::Sender<Msg>>>,
}

impl Shared {
    /// Whether the run is to stop.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Records the first error a rule raised and stops the run.
    pub fn fail(&self, e: PyErr) {
        if let Ok(mut slot) = self.error.lock()
            && slot.is_none()
        {
            *slot = Some(e);
        }
        self.stop.store(true, Ordering::SeqCst);
    }

    /// The error a rule raised, if any (taken: a later call returns `None`).
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut slot| slot.take())
    }

    /// Ready for another call (a run's writes reuse its rules).
    pub fn reset(&self) {
        self.stop.store(false, Ordering::SeqCst);
        self.done.store(0, Ordering::SeqCst);
    }

    /// Where Python rules send their calls while a thread waits in
    /// [`crate::runs::detached`]; `None` when no thread does.
    pub fn set_executor(&self, tx: Option<mpsc::Sender<Msg>>) {
        if let Ok(mut slot) = self.executor.lock() {
            *slot = tx;
        }
    }

    fn executor(&self) -> Option<mpsc::Sender<Msg>> {
        self.executor.lock().ok().and_then(|slot| slot.clone())
    }
}

/// A method written in Python: a `sosh.Rule` (or `sosh.OracleRule`) object, copied for every
/// trial (`copy.deepcopy`), so state a rule keeps on `self` belongs to one trial.
pub struct PyMethod {
    name: String,
    oracle: bool,
    template: Py<PyAny>,
    shared: Arc<Shared>,
}

impl PyMethod {
    /// The method `name` (an oracle when `oracle`) running copies of `template`.
    pub fn new(name: String, oracle: bool, template: Py<PyAny>, shared: Arc<Shared>) -> Self {
        Self {
            name,
            oracle,
            template,
            shared,
        }
    }

    fn make(&self, ctx: &StepContext<'_>) -> StepRule {
        let obj = Python::attach(|py| {
            let copied = py
                .import(intern!(py, "copy"))
                .and_then(|m| m.getattr(intern!(py, "deepcopy")))
                .and_then(|deepcopy| deepcopy.call1((self.template.bind(py),)));
            match copied {
                Ok(obj) => Some(obj.unbind()),
                Err(e) => {
                    self.shared.fail(e);
                    None
                }
            }
        });
        let rule = PyStepRule {
            obj,
            started: false,
            shared: self.shared.clone(),
            dt: ctx.dt,
            trial: ctx.trial,
            positions: ctx.formation.positions().to_vec(),
            name: self.name.clone(),
            buffers: Arc::default(),
        };
        if self.oracle {
            StepRule::Oracle(Box::new(rule))
        } else {
            StepRule::Local(Box::new(rule))
        }
    }
}

impl Mitigation for PyMethod {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn is_oracle(&self) -> bool {
        self.oracle
    }

    /// One Python call per agent: correct, and only for callers that drive agents one by one
    /// (the simulator runs [`PyMethod::step_rule`]).
    fn agent_rule(&self, ctx: &AgentContext<'_>) -> AgentRule {
        self.make(&StepContext {
            graph: ctx.graph,
            formation: ctx.formation,
            dt: ctx.dt,
            trial: 0,
        })
        .per_agent()
    }

    fn step_rule(&self, ctx: &StepContext<'_>) -> Option<StepRule> {
        Some(self.make(ctx))
    }
}

/// One trial's copy of a Python rule.
struct PyStepRule {
    /// `None` once copying it failed (the run is stopping).
    obj: Option<Py<PyAny>>,
    started: bool,
    shared: Arc<Shared>,
    dt: f64,
    trial: usize,
    positions: Vec<f64>,
    name: String,
    buffers: Arc<Mutex<Buffers>>,
}

/// Rows of `dim` values as an `(len/dim, dim)` float array (taking the vector).
fn rows(py: Python<'_>, values: Vec<f64>, dim: usize) -> PyResult<Bound<'_, PyAny>> {
    let n = values.len() / dim.max(1);
    Ok(PyArray1::from_vec(py, values).reshape([n, dim])?.into_any())
}

/// Indices as an `int64` array.
fn indices(values: &[usize]) -> Vec<i64> {
    values.iter().map(|&x| x as i64).collect()
}

/// What a rule's copy gets when its trial starts (`Rule._sosh_start`).
struct Start {
    n: usize,
    dim: usize,
    dt: f64,
    trial: usize,
    offsets: Vec<i64>,
    neighbors: Vec<i64>,
    desired: Vec<f64>,
    positions: Vec<f64>,
}

/// A trial's arrays, reused from step to step: the worker copies a step's inputs in, the
/// waiting thread makes the rule's NumPy arrays from them and writes `u` back. Neither
/// allocates per step on the worker (memory a worker thread allocates and another frees
/// makes NumPy's arrays slower to fill).
#[derive(Default)]
struct Buffers {
    own: Vec<f64>,
    received: Vec<f64>,
    attacked: Vec<bool>,
    /// Per link what arrived ([`arrival_code`]); empty when every message arrived.
    arrivals: Vec<u8>,
    u: Vec<f64>,
}

/// `Step.in_use` and `Step.fresh` come from these codes (`_rules.py`).
fn arrival_code(a: Arrival) -> u8 {
    match a {
        Arrival::Fresh => 0,
        Arrival::Held => 1,
        Arrival::Absent => 2,
    }
}

/// One step's call of a rule.
struct Call {
    name: String,
    start: Option<Start>,
    k: usize,
    n: usize,
    dim: usize,
    oracle: bool,
    buffers: Arc<Mutex<Buffers>>,
}

impl Call {
    /// Calls `Rule._sosh_step` (after `_sosh_start` at a trial's first step) and leaves `u`
    /// in the buffers.
    fn run(self, py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<()> {
        let (n, dim) = (self.n, self.dim);
        if let Some(st) = self.start {
            obj.call_method1(
                intern!(py, "_sosh_start"),
                (
                    st.n,
                    st.dim,
                    st.dt,
                    st.trial,
                    PyArray1::from_vec(py, st.offsets),
                    PyArray1::from_vec(py, st.neighbors),
                    rows(py, st.desired, dim)?,
                    rows(py, st.positions, dim)?,
                ),
            )?;
        }
        let mut b = self
            .buffers
            .lock()
            .map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("rule buffers poisoned"))?;
        let own = PyArray1::from_slice(py, &b.own).reshape([n, dim])?;
        let links = b.received.len() / dim.max(1);
        let received = PyArray1::from_slice(py, &b.received).reshape([links, dim])?;
        let arrivals = (!b.arrivals.is_empty()).then(|| PyArray1::from_slice(py, &b.arrivals));
        let out = if self.oracle {
            let attacked = PyArray1::from_slice(py, &b.attacked);
            let args = (self.k, own, received, attacked, arrivals);
            obj.call_method1(intern!(py, "_sosh_step"), args)?
        } else {
            obj.call_method1(intern!(py, "_sosh_step"), (self.k, own, received, arrivals))?
        };
        let wrong = |shape: String| {
            PyValueError::new_err(format!(
                "rule {:?}: control returned an array of shape {shape}, expected ({n}, {dim})",
                self.name
            ))
        };
        let arr: PyReadonlyArray2<'_, f64> = out.extract().map_err(|_| {
            wrong(
                out.getattr(intern!(py, "shape"))
                    .and_then(|s| s.repr())
                    .map_or_else(|_| "?".into(), |s| s.to_string()),
            )
        })?;
        if arr.shape() != [n, dim] {
            let shape = arr.shape();
            return Err(wrong(format!("({}, {})", shape[0], shape[1])));
        }
        b.u.clear();
        b.u.extend_from_slice(arr.as_slice()?);
        Ok(())
    }
}

impl PyStepRule {
    fn call(&mut self, view: &StepView<'_>, attacked: Option<&[bool]>, u: &mut [f64]) {
        if self.shared.stopped() {
            return;
        }
        let Some(obj) = self.obj.take() else {
            return;
        };
        let (n, dim) = (view.n(), view.dim);
        let start = (!self.started).then(|| Start {
            n,
            dim,
            dt: self.dt,
            trial: self.trial,
            offsets: indices(view.offsets),
            neighbors: indices(view.neighbors),
            desired: view.desired.to_vec(),
            positions: self.positions.clone(),
        });
        self.started = true;
        if let Ok(mut b) = self.buffers.lock() {
            b.own.clear();
            b.own.extend_from_slice(view.own);
            b.received.clear();
            b.received.extend_from_slice(view.received);
            b.attacked.clear();
            b.attacked.extend_from_slice(attacked.unwrap_or(&[]));
            b.arrivals.clear();
            b.arrivals
                .extend(view.arrivals.iter().map(|&a| arrival_code(a)));
        }
        let call = Call {
            name: self.name.clone(),
            start,
            k: view.k,
            n,
            dim,
            oracle: attacked.is_some(),
            buffers: self.buffers.clone(),
        };
        let work = move |py: Python<'_>| {
            let result = call.run(py, obj.bind(py));
            (obj, result)
        };
        let done = match self.shared.executor() {
            // On the waiting thread: send the call, wait for its answer.
            Some(tx) => {
                let (reply, answer) = mpsc::sync_channel(1);
                let job: Job = Box::new(move |py| {
                    let _ = reply.send(work(py));
                });
                if tx.send(Msg::Job(job)).is_ok() {
                    answer.recv().ok()
                } else {
                    None
                }
            }
            None => Some(Python::attach(work)),
        };
        match done {
            Some((obj, Ok(()))) => {
                self.obj = Some(obj);
                if let Ok(b) = self.buffers.lock() {
                    u.copy_from_slice(&b.u);
                }
            }
            Some((obj, Err(e))) => {
                self.obj = Some(obj);
                self.shared.fail(e);
            }
            None => self.shared.fail(pyo3::exceptions::PyRuntimeError::new_err(
                "a Python rule's call was lost: the waiting thread stopped",
            )),
        }
    }
}

impl LocalStepRule for PyStepRule {
    fn control(&mut self, view: &StepView<'_>, u: &mut [f64]) {
        self.call(view, None, u);
    }
}

impl OracleStepRule for PyStepRule {
    fn control(&mut self, view: &StepView<'_>, truth: &Truth<'_>, u: &mut [f64]) {
        self.call(view, Some(truth.attacked), u);
    }
}
