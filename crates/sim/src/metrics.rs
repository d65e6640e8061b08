//! Formation error `V[k]` and the paper's four metrics on an error curve.

use sosh_graph::Formation;

use crate::spec::{ConfigError, Metric, MetricsSpec};

/// Formation error over all formation pairs, `V = ½ Σ_{i<j} ‖x_i − x_j − d_ij‖²`.
///
/// The sum runs over every pair of agents, not over the communication links: it measures
/// the shape, whatever the network. On a directed graph it is therefore neither a sum over
/// arcs nor over the underlying edges, and a digraph and the undirected graph with the same
/// states have the same `V`.
///
/// Computed as `(N/2) Σ_i ‖z_i − z̄‖²` with deviations `z_i = x_i − p_i`, the same sum in
/// `O(N)`; centring first keeps tiny errors exact even when the whole formation has drifted
/// far from the origin.
///
/// # Panics
/// If `x.len() != formation.positions().len()`.
pub fn formation_error(x: &[f64], formation: &Formation) -> f64 {
    let p = formation.positions();
    assert_eq!(x.len(), p.len(), "state and formation sizes differ");
    let n = formation.n_agents();
    let dim = formation.dim();
    let mut mean = vec![0.0; dim];
    for i in 0..n {
        for c in 0..dim {
            mean[c] += x[i * dim + c] - p[i * dim + c];
        }
    }
    mean.iter_mut().for_each(|m| *m /= n as f64);
    let mut sum = 0.0;
    for i in 0..n {
        for c in 0..dim {
            let w = x[i * dim + c] - p[i * dim + c] - mean[c];
            sum += w * w;
        }
    }
    0.5 * n as f64 * sum
}

/// How the four metrics are read off a curve `V[0..=steps]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSpec {
    /// `V_100 = V[v_at]`.
    pub v_at: usize,
    /// Inclusive window of `V_∞`.
    pub window: (usize, usize),
    /// `AUC = Σ_{k=0}^{auc_end} V[k] Δt`.
    pub auc_end: usize,
    /// `T_1%` threshold as a fraction of `V[0]`.
    pub settle_fraction: f64,
    /// Δt.
    pub dt: f64,
    /// Bootstrap resamples.
    pub bootstrap: usize,
    /// Curve length `steps + 1`.
    pub len: usize,
    /// Fewest survivors reported without a mark (`None`: all trials).
    pub min_survivors: Option<usize>,
}

/// The paper's metrics on one curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveMetrics {
    /// `V_100`.
    pub v_at: f64,
    /// `V_∞`.
    pub v_inf: f64,
    /// `AUC_0–100`.
    pub auc: f64,
    /// `T_1%`, `None` when the curve never gets there.
    pub t_settle: Option<usize>,
}

impl CurveMetrics {
    /// The value of a curve metric (`T_1%` as `+∞` when never reached), `None` for a metric
    /// that is not of a curve.
    pub fn get(&self, metric: Metric) -> Option<f64> {
        match metric {
            Metric::V100 => Some(self.v_at),
            Metric::Vinf => Some(self.v_inf),
            Metric::Auc => Some(self.auc),
            Metric::T1 => Some(self.t_settle.map_or(f64::INFINITY, |t| t as f64)),
            _ => None,
        }
    }

    /// Metric values in [`Metric::CURVE`] order, `T_1%` as `+∞` when never reached.
    pub fn values(&self) -> [f64; 4] {
        [
            self.v_at,
            self.v_inf,
            self.auc,
            self.t_settle.map_or(f64::INFINITY, |t| t as f64),
        ]
    }
}

impl MetricSpec {
    /// Validates a [`MetricsSpec`] for a run of `steps` updates.
    pub fn from_spec(spec: &MetricsSpec, steps: usize, dt: f64) -> Result<Self, ConfigError> {
        let spec = &spec.resolved(steps);
        let (v_at, auc_end) = (spec.v_at.unwrap_or(0), spec.auc_end.unwrap_or(0));
        let [a, b] = spec.steady_window.unwrap_or([0, 0]);
        if a > b || b > steps {
            return Err(ConfigError::new(
                "metrics.steady_window",
                format!("needs start <= end <= steps = {steps}, got [{a}, {b}]"),
            ));
        }
        if v_at > steps {
            return Err(ConfigError::new(
                "metrics.v_at",
                format!("must be <= steps = {steps}, got {v_at}"),
            ));
        }
        if auc_end > steps {
            return Err(ConfigError::new(
                "metrics.auc_end",
                format!("must be <= steps = {steps}, got {auc_end}"),
            ));
        }
        if spec.bootstrap < 2 {
            return Err(ConfigError::new(
                "metrics.bootstrap",
                format!("must be >= 2 resamples, got {}", spec.bootstrap),
            ));
        }
        if !(spec.settle_fraction > 0.0 && spec.settle_fraction < 1.0) {
            return Err(ConfigError::new(
                "metrics.settle_fraction",
                format!("must be in (0, 1), got {}", spec.settle_fraction),
            ));
        }
        Ok(Self {
            v_at,
            window: (a, b),
            auc_end,
            settle_fraction: spec.settle_fraction,
            dt,
            bootstrap: spec.bootstrap,
            len: steps
                .checked_add(1)
                .ok_or_else(|| ConfigError::new("steps", format!("{steps} is too large")))?,
            min_survivors: spec.min_survivors,
        })
    }

    /// Evaluates the metrics on a full-length curve.
    ///
    /// # Panics
    /// If `curve.len() < self.len`.
    pub fn evaluate(&self, curve: &[f64]) -> CurveMetrics {
        assert!(curve.len() >= self.len, "curve shorter than the horizon");
        let (a, b) = self.window;
        let v_inf = curve[a..=b].iter().sum::<f64>() / (b - a + 1) as f64;
        let auc = curve[..=self.auc_end].iter().sum::<f64>() * self.dt;
        let level = self.settle_fraction * curve[0];
        let t_settle = curve[..self.len].iter().position(|&v| v <= level);
        CurveMetrics {
            v_at: curve[self.v_at],
            v_inf,
            auc,
            t_settle,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formation_error_matches_the_pairwise_sum() {
        let f = Formation::regular_polygon(5, 1.0).unwrap();
        let x: Vec<f64> = (0..10)
            .map(|i| ((i * 7 % 5) as f64) * 0.3 - 100.0)
            .collect();
        let mut direct = 0.0;
        for i in 0..5 {
            for j in i + 1..5 {
                let d = f.displacement(i, j);
                for c in 0..2 {
                    let e = x[i * 2 + c] - x[j * 2 + c] - d[c];
                    direct += 0.5 * e * e;
                }
            }
        }
        assert!((formation_error(&x, &f) - direct).abs() < 1e-9 * direct);
        // In formation, anywhere: zero up to round-off.
        let shifted = f.translated(&[1e3, -2e3]);
        assert!(formation_error(shifted.positions(), &f) < 1e-18);
    }

    #[test]
    fn metrics_of_a_geometric_curve() {
        let spec = MetricSpec::from_spec(
            &MetricsSpec {
                v_at: Some(2),
                steady_window: Some([3, 4]),
                auc_end: Some(2),
                settle_fraction: 0.01,
                bootstrap: 2,
                min_survivors: None,
            },
            5,
            0.5,
        )
        .unwrap();
        let curve = [1.0, 0.1, 0.01, 0.001, 0.0001, 0.00001];
        let m = spec.evaluate(&curve);
        assert_eq!(m.v_at, 0.01);
        assert!((m.v_inf - 0.00055).abs() < 1e-15);
        assert!((m.auc - 1.11 * 0.5).abs() < 1e-15);
        assert_eq!(m.t_settle, Some(2));
        assert_eq!(spec.evaluate(&[1.0; 6]).t_settle, None);
    }
}
