//! The terms of a resource estimate: bytes per buffer by phase, the factors that drive
//! them, and the constants behind each.

/// Bytes of a run, term by term: what sosh-sim's `Resources::estimate` checks against the
/// memory limit. Each term sums the buffers the engine allocates for it, from the config's
/// sizes alone; `crates/sim/tests/memory_estimate.rs` runs workloads in fresh processes and
/// compares the sum with their measured peak (`VmHWM`). The program itself (code, thread
/// stacks, allocator arenas: a few MB) and the writers of a command's output folder are not
/// counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryTerms {
    /// The validated experiment: the graph's CSR, the formation, detection thresholds and
    /// the config's lists.
    pub experiment: f64,
    /// The experiments of the detection scenarios and κ-sweep runs, each like `experiment`.
    pub derived: f64,
    /// What the run keeps for its summaries and tables: curves, trial records, bootstrap.
    pub outcomes: f64,
    /// One running trial of the method that needs most: its states, index arrays, per-link
    /// buffers and noise draws.
    pub trial: f64,
    /// Trials running at once: (method, trial) jobs, at most the threads assumed.
    pub trials_at_once: f64,
    /// One trial split across a team of threads (fewer jobs than threads on a graph of at
    /// least 20 000 agents; 0 when that cannot happen).
    pub team_trial: f64,
    /// Inline calibration, which runs before the run: its experiment copy, calibrators,
    /// kept residuals and monitoring trials.
    pub calibration: f64,
    /// Recorded trajectories, after the run, and the trial recording them.
    pub trajectories: f64,
}

impl MemoryTerms {
    /// The running phase: the trials at once, or one trial on a team.
    pub fn running(&self) -> f64 {
        (self.trials_at_once * self.trial).max(self.team_trial)
    }

    /// The peak: the experiments and outcomes, held throughout, plus the largest of the
    /// phases that follow each other (calibration, the run, the recording of trajectories).
    pub fn total(&self) -> f64 {
        self.experiment
            + self.derived
            + self.outcomes
            + self.running().max(self.calibration).max(self.trajectories)
    }
}

/// Estimated peak memory and work of a run, with the config key that dominates each.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Bytes.
    pub memory_bytes: f64,
    /// The key whose value drives the memory estimate, and that value.
    pub memory_key: (String, String),
    /// Updates (see [`Limits::work`](super::Limits::work)).
    pub work: f64,
    /// The key whose value drives the work estimate, and that value.
    pub work_key: (String, String),
}

/// Trials the estimate assumes to be running at once, whatever the machine's thread count:
/// each holds its per-agent and per-link buffers (inline calibration as many per-trial
/// calibrators). Fixed, so that a config is accepted or refused alike on 1 or 64 threads;
/// it is the worst case of machines of up to 16 threads (on more, the per-trial share of the
/// peak, small next to the curves except on large graphs, can exceed its estimate).
pub const ESTIMATE_THREADS: usize = 16;

/// No estimate above this many bytes is accepted, whatever the limits: 2^47 bytes (128 TiB),
/// the user address space of x86-64. Every size that passes thus fits one allocation, and a
/// product of sizes fits a `usize`.
pub const MAX_ADDRESSABLE_BYTES: f64 = (1u64 << 47) as f64;

/// Most entries of a list that does not grow with the graph: `[[method]]`,
/// `[[detection.scenario]]`, `detection.kappa_sweep` and `trajectories.trials` (each entry
/// is a table column, a run or a recording).
pub const MAX_LIST_ENTRIES: usize = 10_000;

/// Bytes of a validated experiment besides its graph and lists (about 3.5 kB for the paper's
/// pentagon), with margin: every scenario and κ-sweep run validates its own.
pub const EXPERIMENT_BYTES: f64 = 8192.0;
/// Bytes per `[[method]]`: its spec, built rule and name, per experiment that holds it.
pub const METHOD_BYTES: f64 = 1024.0;
/// Bytes per directed link of detection thresholds ([`sosh_detect::LinkStats`]: agent,
/// neighbour, count, mean, std).
pub const THRESHOLD_LINK_BYTES: f64 = 40.0;
/// Bytes per agent of detection thresholds ([`sosh_detect::Stats`]).
pub const THRESHOLD_AGENT_BYTES: f64 = 24.0;
/// Bytes per recorded `V[k]` of a (method, trial): the curve, its copies in the summary
/// and its row of `curves.parquet`.
pub const CURVE_BYTES: f64 = 48.0;
/// Bytes of a trial's outcome besides its curve (the record, its attacked set, flags and
/// detections of a few entries).
pub const OUTCOME_BYTES: f64 = 256.0;
/// Bytes per directed link of a per-agent calibrator ([`sosh_detect::Calibrator`]): its copy
/// of the neighbour index (8) and the running statistics (24).
pub const CALIBRATOR_LINK_BYTES: f64 = 32.0;
/// Bytes per agent of a calibrator: its CSR offset (8) and the agent's running statistics.
pub const CALIBRATOR_AGENT_BYTES: f64 = 32.0;
/// Residuals inline calibration keeps at most (beyond, it streams), 8 bytes each.
pub const CALIBRATION_STORE: f64 = (1u64 << 22) as f64;
/// Bytes per agent of a per-agent rule of the trial loop through the rules (the boxed rule
/// and its small buffers).
pub const RULE_AGENT_BYTES: f64 = 96.0;

/// A factor of an estimate: its size and the config key (with its value as shown) it comes
/// from.
#[derive(Debug, Clone)]
pub struct Factor {
    /// How large it is (what the estimate compares).
    pub size: f64,
    /// The config key it comes from.
    pub key: &'static str,
    /// The key's value as shown.
    pub value: String,
}

impl Factor {
    /// A factor of `size` from `key` with value `value`.
    pub fn new(key: &'static str, value: String, size: f64) -> Factor {
        Factor { size, key, value }
    }

    /// A count `v` from `key`.
    pub fn scalar(key: &'static str, v: usize) -> Factor {
        Factor::new(key, v.to_string(), v as f64)
    }

    /// A list of `len` entries at `key`.
    pub fn list(key: &'static str, len: usize) -> Factor {
        Factor::new(key, format!("a list of {len} entries"), len as f64)
    }

    /// The same key and value, compared by `size`.
    pub fn sized(&self, size: f64) -> Factor {
        Factor {
            size,
            ..self.clone()
        }
    }
}

/// The largest factor, the first of equals.
pub fn largest<const N: usize>(factors: [Factor; N]) -> Factor {
    factors
        .into_iter()
        .reduce(|a, b| if b.size > a.size { b } else { a })
        .expect("at least one factor")
}

/// The sum of `terms` (amount, driving factor) and the factor of the largest, the first of
/// equals.
pub fn total<const N: usize>(terms: [(f64, Factor); N]) -> (f64, Factor) {
    let sum = terms.iter().map(|t| t.0).sum();
    let top = terms
        .into_iter()
        .reduce(|a, b| if b.0 > a.0 { b } else { a })
        .expect("at least one term");
    (sum, top.1)
}

/// A byte count for messages (`1.2 GB`).
pub fn human_bytes(b: f64) -> String {
    if !b.is_finite() {
        return "more than 1e308 bytes".into();
    }
    match b {
        b if b >= 1e21 => format!("{b:.1e} bytes"),
        b if b >= 1e18 => format!("{:.1} EB", b / 1e18),
        b if b >= 1e15 => format!("{:.1} PB", b / 1e15),
        b if b >= 1e12 => format!("{:.1} TB", b / 1e12),
        b if b >= 1e9 => format!("{:.1} GB", b / 1e9),
        b if b >= 1e6 => format!("{:.1} MB", b / 1e6),
        b => format!("{:.0} kB", (b / 1e3).ceil()),
    }
}
