//! The trial loop of the built-in methods: struct-of-arrays state in deviation coordinates
//! `z = x − p`, CSR neighbour lists, one monomorphised kernel per method chosen once per
//! trial, no allocation per step, and optionally the agents of a step split across threads.
//!
//! Only what differs from the honest broadcasts is materialised per step: the received
//! values on links from attacked agents (a few links), kept beside the agents that read
//! them. Everything else an agent reads straight from the broadcast array. The arithmetic of
//! a step is the same however it is split (fixed chunks, reduced in chunk order), so the
//! output does not depend on [`Parallelism`] or the thread count.

use std::cell::Cell;
use std::sync::{Mutex, RwLock, RwLockReadGuard};
use std::time::Instant;

use sosh_mitigate::kernel::{
    HuberKernel, KernelScratch, LocalKernel, NoneKernel, Received, ReceivedLanes, WmsrKernel,
    hallucinate_oracle_deviation,
};
use sosh_mitigate::{Arrival, Kernel};

use crate::attack::AttackMemory;
use crate::dynamics::Dynamics;
use crate::experiment::Experiment;
use crate::network::{Delivery, Losses};
use crate::step::{
    CHUNK, Parallelism, StateView, chunk_sq, chunk_sum, formation_error_chunked,
    formation_error_from_partials, formation_error_from_sums, mean_from_sums, record_memory,
    to_arrays,
};
use crate::team::{
    Block, Blocks, MAX_TEAM, PoisonOnPanic, SpinBarrier, Split, SplitChooser, split_chunks,
};
use crate::trial::{TrialOutcome, TrialSetup};
use links::{HeldLinks, SubgraphLinks};

mod layout;
pub(crate) mod links;
pub(crate) mod pipeline;
mod received;
mod serial;
mod team;
#[cfg(test)]
mod tests;
mod update;

pub(crate) use layout::layout_bytes;
use layout::*;
use received::*;
use serial::*;
use team::*;
use update::*;

/// Runs one trial with `kernel`; `None` when the dimension has no kernel (then the
/// per-agent rules run from `setup`, untouched). A local kernel frees the setup's initial
/// states once its layout holds them.
pub(crate) fn simulate(
    exp: &Experiment,
    kernel: Kernel,
    method: usize,
    trial: usize,
    setup: &mut TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    match exp.formation.dim() {
        1 => dispatch::<1>(exp, kernel, method, trial, setup, par),
        2 => dispatch::<2>(exp, kernel, method, trial, setup, par),
        3 => dispatch::<3>(exp, kernel, method, trial, setup, par),
        _ => None,
    }
}

fn dispatch<const D: usize>(
    exp: &Experiment,
    kernel: Kernel,
    method: usize,
    trial: usize,
    setup: &mut TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    let (m, t) = (method, trial);
    match kernel {
        Kernel::Pipeline { detection, oracle } => {
            pipeline::run::<D>(exp, &detection, oracle, m, t, &*setup, par, None)
        }
        Kernel::None => run::<D, _>(exp, &NoneKernel, None, m, t, setup, par),
        Kernel::Huber { c } => run::<D, _>(exp, &HuberKernel { c }, None, m, t, setup, par),
        Kernel::Wmsr { f, variant } => {
            run::<D, _>(exp, &WmsrKernel { f, variant }, None, m, t, setup, par)
        }
        Kernel::SoshOracle { gamma, m: mm } => {
            run::<D, _>(exp, &NoneKernel, Some((gamma, mm)), m, t, setup, par)
        }
    }
}

/// The pipeline kernel with an observer of every agent's link statuses (calibration).
pub(crate) fn pipeline_observed<const D: usize>(
    exp: &Experiment,
    detection: &std::sync::Arc<sosh_mitigate::DetectionSetup>,
    oracle: Option<(f64, f64)>,
    method: usize,
    trial: usize,
    setup: &TrialSetup,
    observer: &mut dyn FnMut(usize, usize, &[sosh_mitigate::LinkStatus]),
) -> Option<TrialOutcome> {
    pipeline::run::<D>(
        exp,
        detection,
        oracle,
        method,
        trial,
        setup,
        Parallelism::Serial,
        Some(observer),
    )
}

/// Runs `op` compiled for the widest vector instructions this machine has (AVX2 on x86-64;
/// the whole of `op` must be `#[inline(always)]`, see [`Update`]),
/// chosen at run time: the lanes' loops then work on 4 doubles per instruction. The
/// operations are the same IEEE ones (no contraction into fused multiply-adds), so the
/// same bits on any machine.
#[inline(always)]
fn vectorized<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    pulp::Arch::new().dispatch(op)
}

/// Agents updated side by side by a kernel with lanes ([`LocalKernel::control_lanes`]).
const LANES: usize = 4;

#[allow(clippy::too_many_arguments)]
fn run<const D: usize, K: LocalKernel>(
    exp: &Experiment,
    kernel: &K,
    oracle: Option<(f64, f64)>,
    method: usize,
    trial: usize,
    setup: &mut TrialSetup,
    par: Parallelism,
) -> Option<TrialOutcome> {
    let layout = Layout::<D>::new(exp, setup)?;
    // The layout holds them as deviations; the loop never reads them again.
    setup.x0 = Vec::new();
    let setup = &*setup;
    let threads = rayon::current_num_threads().min(layout.chunks());
    // Links that can be silent or late, and double integrators, run on the calling thread.
    let team = !delivers(exp, &setup.attack)
        && exp.dynamics == Dynamics::Single
        && exp.switching.is_none()
        && exp.directed.as_ref().is_none_or(|d| d.is_symmetric());
    let (curve, diverged_at) = match par {
        Parallelism::Agents if threads > 1 && team => {
            run_team(exp, kernel, oracle, setup, &layout, threads, None)
        }
        _ => run_serial(exp, kernel, oracle, trial, setup, layout, true),
    };
    Some(TrialOutcome {
        method,
        trial,
        curve,
        diverged_at,
        attackers: setup.attack.agents().to_vec(),
        flags: Vec::new(),
        detections: Vec::new(),
        alarms: Default::default(),
    })
}

/// A trial's formation errors `V[k]` and the step it diverged at.
type Curve = (Vec<f64>, Option<usize>);

/// Whether a trial's links can be silent or late (packet loss, delays, denial of service):
/// its loop then keeps the value received on every link ([`Delivery`]).
fn delivers(exp: &Experiment, attack: &crate::Attack) -> bool {
    exp.network.lossy() || exp.network.delayed() || attack.is_dos()
}
