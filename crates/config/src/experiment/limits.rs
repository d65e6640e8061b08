//! The limits on a run's estimated size, installed once per process.

/// Limits on the estimated size of a run, checked before anything is built or allocated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Estimated peak memory, bytes.
    pub memory_bytes: f64,
    /// Estimated work, in agent- and link-updates (one trial step costs `N + 2|E|` per
    /// coordinate), bootstrap curve points and graph-construction pairs.
    pub work: f64,
}

impl Default for Limits {
    /// Sized for a laptop: 4 GB of memory and 1e11 updates (tens of minutes).
    fn default() -> Self {
        Self {
            memory_bytes: 4e9,
            work: 1e11,
        }
    }
}

pub(super) static LIMITS: std::sync::RwLock<Option<Limits>> = std::sync::RwLock::new(None);

impl Limits {
    /// The limits sosh-sim's `Validate::validate` applies in this process.
    pub fn current() -> Limits {
        LIMITS
            .read()
            .map(|l| l.unwrap_or_default())
            .unwrap_or_default()
    }

    /// Sets the limits of this process (a command line's `--max-memory-gb`, `--max-work`).
    pub fn set_current(limits: Limits) {
        if let Ok(mut l) = LIMITS.write() {
            *l = Some(limits);
        }
    }
}
