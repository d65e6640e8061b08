//! The stability sweep as typed tables: per point the theory model's and the simulated loop's
//! radii, certificates (by [`Coordinates`]) and verdicts ([`StabilityRow`]), per (case, Δt)
//! its boundaries ([`Boundary`]) and what the boundaries table supports
//! ([`BoundaryFindings`]).
//!
//! Parsing the sweep file and validating its points is the command line's (it builds the
//! [`StabilityPoint`]s); rendering the tables is sosh-report's.

use rayon::prelude::*;
use sosh_config::sweep::Point;
use sosh_sim::theory::{AtGamma, Case, LoopPoint, Theory, TheoryError, max_lyapunov_residual};
use sosh_stability::{Analysis, Coordinates, LoopReport};

/// A stability point that could not be analysed: the point's name and the cause.
#[derive(Debug, thiserror::Error)]
#[error("{point}")]
pub struct PointError {
    /// The point's name (its assignments).
    pub point: String,
    /// Why the analysis failed.
    #[source]
    pub source: TheoryError,
}

/// A validated point of a stability sweep.
#[derive(Debug, Clone)]
pub struct StabilityPoint {
    /// Position in the plan.
    pub index: usize,
    /// The point's name (its assignments), for errors.
    pub name: String,
    /// The case the point belongs to: the labels of its axes, else the graph and the
    /// attacked agents (`complete5_a2`).
    pub case_label: String,
    /// The theory parameters.
    pub theory: Theory,
    /// The built case.
    pub case: Case,
    /// Key of everything the certificate depends on: points with equal keys share one
    /// analysis.
    pub system_key: String,
    /// The value of every swept path at this point (one-line text, empty where unset).
    pub swept: Vec<String>,
}

impl StabilityPoint {
    /// The point `point` of a plan whose swept paths are `swept_paths`, with its theory
    /// parameters, case and system key.
    pub fn new(
        point: &Point,
        theory: Theory,
        case: Case,
        system_key: String,
        swept_paths: &[String],
    ) -> StabilityPoint {
        let case_label = if point.labels.is_empty() {
            let a: Vec<String> = case.attacked.iter().map(|a| a.to_string()).collect();
            format!("{}_a{}", case.graph, a.join("-"))
        } else {
            point.labels.join("_")
        };
        let swept = swept_paths
            .iter()
            .map(|p| {
                point
                    .assignments
                    .iter()
                    .find(|(q, _)| q == p)
                    .map(|(_, v)| match v.as_str() {
                        Some(s) => s.to_string(),
                        None => v.to_string().replace('\n', " "),
                    })
                    .unwrap_or_default()
            })
            .collect();
        StabilityPoint {
            index: point.index,
            name: point.name(),
            case_label,
            theory,
            case,
            system_key,
            swept,
        }
    }
}

/// The paper-form certificate in one set of coordinates (NaN where it does not exist).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Certificate {
    /// γ_cert = √(α/λ_max(Q_e)).
    pub gamma_cert: f64,
    /// The bound with the cross term.
    pub gamma_cert_cross_term: f64,
}

/// One point of a stability sweep: the theory model beside the simulated loop.
#[derive(Debug, Clone)]
pub struct StabilityRow {
    /// Position in the plan.
    pub index: usize,
    /// The case label.
    pub case: String,
    /// The graph's name.
    pub graph: String,
    /// The attacked agents, comma-separated.
    pub attacked: String,
    /// N.
    pub n_agents: u32,
    /// Δt.
    pub dt: f64,
    /// Δt/(2/λ_max).
    pub dt_fraction: f64,
    /// M.
    pub m: f64,
    /// γ.
    pub gamma: f64,
    /// ρ(Γ − γP).
    pub rho_linear: f64,
    /// The theory model's simulated per-step rate (infinite if it diverged before a fit).
    pub decay_rate_sim: f64,
    /// ρ(Γ − γP) < 1.
    pub stable_linear: bool,
    /// The theory model's simulation decayed.
    pub stable_sim: bool,
    /// The theory model's simulation left the divergence bound.
    pub diverged_sim: bool,
    /// ρ of the nominal error dynamics (disagreement coordinates).
    pub rho_nominal: f64,
    /// The certificates, in the order of [`Coordinates::ALL`] (see [`StabilityRow::cert`]).
    pub certs: [Certificate; 3],
    /// λ_max(Q_e) in the disagreement coordinates (NaN without a certificate).
    pub lambda_max_q: f64,
    /// Largest Lyapunov residual over the coordinates with a certificate.
    pub lyapunov_residual: f64,
    /// The theory model's boundary γ*.
    pub gamma_star: f64,
    /// γ* of the error model.
    pub gamma_star_error_model: f64,
    /// λ_max(L).
    pub lambda_max_l: f64,
    /// The simulated loop (the SOSH oracle as sosh runs it): ρ(J(γ)).
    pub loop_rho: f64,
    /// The simulated loop's fitted rate (NaN without a known equilibrium).
    pub loop_decay_rate_sim: f64,
    /// The simulated loop decayed (`None` without a known equilibrium).
    pub loop_stable_sim: Option<bool>,
    /// The simulated loop left the divergence bound.
    pub loop_diverged_sim: Option<bool>,
    /// The simulated loop's boundary γ*.
    pub loop_gamma_star: f64,
    /// The paper's bound in the loop's terms.
    pub loop_gamma_cert_paper_form: f64,
    /// The loop's proven bound.
    pub loop_gamma_cert_cross_term: f64,
    /// The value of every swept path (one-line text).
    pub swept: Vec<String>,
}

impl StabilityRow {
    /// The certificate in coordinates `c`.
    pub fn cert(&self, c: Coordinates) -> Certificate {
        let k = Coordinates::ALL
            .iter()
            .position(|&x| x == c)
            .expect("Coordinates::ALL lists every coordinate system");
        self.certs[k]
    }

    /// The paper's γ_cert (disagreement coordinates).
    pub fn gamma_cert(&self) -> f64 {
        self.cert(Coordinates::Disagreement).gamma_cert
    }

    /// 0 < γ < γ_cert and yet ρ(Γ − γP) ≥ 1: the paper's bound certifies an unstable γ.
    pub fn within_cert_but_unstable(&self) -> bool {
        self.gamma < self.gamma_cert() && !self.stable_linear && self.gamma > 0.0
    }

    /// ρ(J(γ)) < 1.
    pub fn loop_stable_linear(&self) -> bool {
        self.loop_rho < 1.0
    }

    /// 0 < γ below the loop's paper-form bound and yet ρ(J(γ)) ≥ 1.
    pub fn loop_within_cert_but_unstable(&self) -> bool {
        self.gamma > 0.0 && self.gamma < self.loop_gamma_cert_paper_form && self.loop_rho >= 1.0
    }
}

/// The analyses of a sweep's distinct systems (one per system key).
pub struct Systems {
    keys: Vec<String>,
    analyses: Vec<(Analysis, LoopReport)>,
}

impl Systems {
    /// The number of distinct systems.
    pub fn len(&self) -> usize {
        self.analyses.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.analyses.is_empty()
    }

    fn of(&self, key: &str) -> &(Analysis, LoopReport) {
        let k = self
            .keys
            .iter()
            .position(|q| q == key)
            .expect("every point's system was analysed");
        &self.analyses[k]
    }
}

/// The theory model's analysis and the simulated loop's boundary and bounds of every
/// distinct system of `points`, in parallel on the rayon pool.
pub fn analyse_systems(points: &[StabilityPoint]) -> Result<Systems, PointError> {
    let mut firsts: Vec<&StabilityPoint> = Vec::new();
    for p in points {
        if !firsts.iter().any(|q| q.system_key == p.system_key) {
            firsts.push(p);
        }
    }
    let analyses = firsts
        .par_iter()
        .map(|p| {
            let err = |source| PointError {
                point: p.name.clone(),
                source,
            };
            let a = p.case.analyse(p.theory.alpha).map_err(err)?;
            let lp = p.case.oracle_loop(&p.theory).map_err(err)?;
            Ok((a, lp.report))
        })
        .collect::<Result<_, PointError>>()?;
    Ok(Systems {
        keys: firsts.iter().map(|p| p.system_key.clone()).collect(),
        analyses,
    })
}

/// Every point's row, in plan order, computed in parallel on the rayon pool; `tick` is
/// called once per point done.
pub fn stability_rows(
    points: &[StabilityPoint],
    systems: &Systems,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<StabilityRow>, PointError> {
    points
        .par_iter()
        .map(|p| {
            let err = |source| PointError {
                point: p.name.clone(),
                source,
            };
            let (a, lp) = systems.of(&p.system_key);
            let at = p.case.at_gamma(&p.theory).map_err(err)?;
            let point = p.case.oracle_loop_point(&p.theory).map_err(err)?;
            tick();
            Ok(make_row(p, a, at, lp, point))
        })
        .collect()
}

fn make_row(
    p: &StabilityPoint,
    a: &Analysis,
    at: AtGamma,
    lp: &LoopReport,
    point: LoopPoint,
) -> StabilityRow {
    let certs = Coordinates::ALL.map(|c| {
        a.coordinate(c)
            .certificate
            .as_ref()
            .map(|c| Certificate {
                gamma_cert: c.gamma_cert,
                gamma_cert_cross_term: c.gamma_cert_cross_term,
            })
            .unwrap_or(Certificate {
                gamma_cert: f64::NAN,
                gamma_cert_cross_term: f64::NAN,
            })
    });
    let dis = a.coordinate(Coordinates::Disagreement);
    let residual = max_lyapunov_residual(a);
    StabilityRow {
        index: p.index,
        case: p.case_label.clone(),
        graph: p.case.graph.clone(),
        attacked: p
            .case
            .attacked
            .iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
            .join(","),
        n_agents: p.case.network.n_agents() as u32,
        dt: p.case.dt,
        dt_fraction: p.case.dt / a.step_size_limit,
        m: p.theory.m,
        gamma: p.theory.gamma,
        rho_linear: at.rho_linear,
        decay_rate_sim: at.decay_rate_sim,
        stable_linear: at.stable_linear(),
        stable_sim: at.stable_sim,
        diverged_sim: at.diverged_sim,
        rho_nominal: dis.rho_nominal,
        certs,
        lambda_max_q: dis
            .certificate
            .as_ref()
            .map(|c| c.lambda_max_q)
            .unwrap_or(f64::NAN),
        lyapunov_residual: residual,
        gamma_star: a.gamma_star.unwrap_or(f64::NAN),
        gamma_star_error_model: a.gamma_star_error_model.unwrap_or(f64::NAN),
        lambda_max_l: a.lambda_max_l,
        loop_rho: point.rho,
        loop_decay_rate_sim: point.decay_rate_sim.unwrap_or(f64::NAN),
        loop_stable_sim: point.stable_sim,
        loop_diverged_sim: point.diverged_sim,
        loop_gamma_star: lp.gamma_star.unwrap_or(f64::NAN),
        loop_gamma_cert_paper_form: lp.gamma_cert_paper_form.unwrap_or(f64::NAN),
        loop_gamma_cert_cross_term: lp.gamma_cert_cross_term.unwrap_or(f64::NAN),
        swept: p.swept.clone(),
    }
}

/// Per M, the first grid γ > 0 at which a verdict holds (`None`: at none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstGamma {
    /// M.
    pub m: f64,
    /// The first such γ.
    pub gamma: Option<f64>,
}

/// The boundaries of one (case, Δt), read at its first M where a single M is meant.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    /// The case label.
    pub case: String,
    /// Δt.
    pub dt: f64,
    /// Δt/(2/λ_max).
    pub dt_fraction: f64,
    /// The theory model's γ_cert.
    pub gamma_cert: f64,
    /// The theory model's γ*.
    pub gamma_star: f64,
    /// Per M, the first γ whose theory-model simulation does not decay.
    pub model_first_unstable: Vec<FirstGamma>,
    /// Grid values (first M) that the certificate covers and that are linearly unstable.
    pub model_certified_unstable: usize,
    /// The simulated loop's γ*.
    pub loop_gamma_star: f64,
    /// The loop's paper-form bound.
    pub loop_gamma_cert_paper_form: f64,
    /// The loop's proven bound.
    pub loop_gamma_cert_cross_term: f64,
    /// Per M, the first γ whose simulated loop does not decay.
    pub loop_first_non_decaying: Vec<FirstGamma>,
    /// Grid values (first M) below the loop's paper-form bound that are linearly unstable.
    pub loop_certified_unstable: usize,
}

/// The boundaries of every (case, Δt), in the order they first appear in `rows`.
pub fn boundaries(rows: &[StabilityRow]) -> Vec<Boundary> {
    let mut out = Vec::new();
    for r in firsts(rows) {
        let same = |q: &&StabilityRow| q.case == r.case && q.dt == r.dt;
        let mut ms: Vec<f64> = Vec::new();
        for q in rows.iter().filter(same) {
            if !ms.contains(&q.m) {
                ms.push(q.m);
            }
        }
        let first = |bad: &dyn Fn(&StabilityRow) -> bool| {
            ms.iter()
                .map(|&m| {
                    let mut grid: Vec<&StabilityRow> =
                        rows.iter().filter(same).filter(|q| q.m == m).collect();
                    grid.sort_by(|a, b| a.gamma.total_cmp(&b.gamma));
                    let gamma = grid
                        .iter()
                        .filter(|q| q.gamma > 0.0)
                        .find(|q| bad(q))
                        .map(|q| q.gamma);
                    FirstGamma { m, gamma }
                })
                .collect()
        };
        let grid: Vec<&StabilityRow> = rows.iter().filter(same).filter(|q| q.m == r.m).collect();
        out.push(Boundary {
            case: r.case.clone(),
            dt: r.dt,
            dt_fraction: r.dt_fraction,
            gamma_cert: r.gamma_cert(),
            gamma_star: r.gamma_star,
            model_first_unstable: first(&|q| !q.stable_sim),
            model_certified_unstable: grid.iter().filter(|q| q.within_cert_but_unstable()).count(),
            loop_gamma_star: r.loop_gamma_star,
            loop_gamma_cert_paper_form: r.loop_gamma_cert_paper_form,
            loop_gamma_cert_cross_term: r.loop_gamma_cert_cross_term,
            loop_first_non_decaying: first(&|q| q.loop_stable_sim == Some(false)),
            loop_certified_unstable: grid
                .iter()
                .filter(|q| q.loop_within_cert_but_unstable())
                .count(),
        });
    }
    out
}

/// The first row of every (case, Δt).
fn firsts(rows: &[StabilityRow]) -> Vec<&StabilityRow> {
    let mut out: Vec<&StabilityRow> = Vec::new();
    for r in rows {
        if !out.iter().any(|c| c.case == r.case && c.dt == r.dt) {
            out.push(r);
        }
    }
    out
}

/// What the boundaries support, over the (case, Δt)s of a [`boundaries`] list (indices into
/// it).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryFindings {
    /// The number of (case, Δt)s.
    pub cases: usize,
    /// The cases where the theory model's certificate covers a linearly unstable γ.
    pub model_certifies_unstable: Vec<usize>,
    /// Where the bound holds: the lowest and the highest γ*/γ_cert, with their case.
    pub ratio_range: Option<((f64, usize), (f64, usize))>,
    /// The simulated loop's γ* over the cases: lowest and highest.
    pub loop_gamma_star_range: (f64, f64),
    /// The number of cases where the loop's paper-form bound covers a linearly unstable γ.
    pub loop_certifies_unstable: usize,
    /// The number of cases whose loop's proven bound lies below its γ*.
    pub proven_below: usize,
}

impl BoundaryFindings {
    /// The findings of `boundaries`.
    pub fn new(boundaries: &[Boundary]) -> BoundaryFindings {
        let model_certifies_unstable: Vec<usize> = (0..boundaries.len())
            .filter(|&k| boundaries[k].model_certified_unstable > 0)
            .collect();
        let ratios: Vec<(f64, usize)> = boundaries
            .iter()
            .enumerate()
            .filter(|(_, b)| b.gamma_star.is_finite() && b.gamma_cert > 0.0)
            .filter(|(k, _)| !model_certifies_unstable.contains(k))
            .map(|(k, b)| (b.gamma_star / b.gamma_cert, k))
            .collect();
        let ratio_range = match (
            ratios.iter().min_by(|a, b| a.0.total_cmp(&b.0)),
            ratios.iter().max_by(|a, b| a.0.total_cmp(&b.0)),
        ) {
            (Some(lo), Some(hi)) => Some((*lo, *hi)),
            _ => None,
        };
        let loop_gamma_star_range = boundaries
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
                (a.min(r.loop_gamma_star), b.max(r.loop_gamma_star))
            });
        BoundaryFindings {
            cases: boundaries.len(),
            model_certifies_unstable,
            ratio_range,
            loop_gamma_star_range,
            loop_certifies_unstable: boundaries
                .iter()
                .filter(|b| b.loop_certified_unstable > 0)
                .count(),
            proven_below: boundaries
                .iter()
                .filter(|b| b.loop_gamma_cert_cross_term < b.loop_gamma_star)
                .count(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(case: &str, m: f64, gamma: f64, rho: f64, cert: f64) -> StabilityRow {
        let c = Certificate {
            gamma_cert: cert,
            gamma_cert_cross_term: cert / 2.0,
        };
        StabilityRow {
            index: 0,
            case: case.into(),
            graph: "g".into(),
            attacked: "1".into(),
            n_agents: 3,
            dt: 0.1,
            dt_fraction: 0.25,
            m,
            gamma,
            rho_linear: rho,
            decay_rate_sim: rho,
            stable_linear: rho < 1.0,
            stable_sim: rho < 1.0,
            diverged_sim: false,
            rho_nominal: 0.9,
            certs: [c, c, c],
            lambda_max_q: 1.0,
            lyapunov_residual: 0.0,
            gamma_star: 0.6,
            gamma_star_error_model: 0.6,
            lambda_max_l: 3.0,
            loop_rho: rho,
            loop_decay_rate_sim: rho,
            loop_stable_sim: Some(rho < 1.0),
            loop_diverged_sim: Some(false),
            loop_gamma_star: 0.6,
            loop_gamma_cert_paper_form: cert,
            loop_gamma_cert_cross_term: 0.1,
            swept: Vec::new(),
        }
    }

    #[test]
    fn verdicts_boundaries_and_findings_follow_the_rows() {
        // Case "a": certified up to 0.3, unstable from 0.6; case "b": certified up to 0.5
        // but already unstable at 0.4.
        let rows = vec![
            row("a", 0.5, 0.0, 0.9, 0.3),
            row("a", 0.5, 0.2, 0.95, 0.3),
            row("a", 0.5, 0.6, 1.1, 0.3),
            row("a", 1.0, 0.2, 1.05, 0.3),
            row("b", 0.5, 0.4, 1.2, 0.5),
        ];
        assert!(
            !rows[0].within_cert_but_unstable(),
            "γ = 0 is never counted"
        );
        assert!(rows[4].within_cert_but_unstable());
        assert_eq!(rows[4].cert(Coordinates::SpanningTree).gamma_cert, 0.5);
        let b = boundaries(&rows);
        assert_eq!(b.len(), 2);
        assert_eq!(
            b[0].model_first_unstable,
            [
                FirstGamma {
                    m: 0.5,
                    gamma: Some(0.6)
                },
                FirstGamma {
                    m: 1.0,
                    gamma: Some(0.2)
                }
            ]
        );
        // Counted at the first M only.
        assert_eq!(b[0].model_certified_unstable, 0);
        assert_eq!(b[1].model_certified_unstable, 1);
        assert_eq!(b[1].loop_certified_unstable, 1);
        let f = BoundaryFindings::new(&b);
        assert_eq!(f.cases, 2);
        assert_eq!(f.model_certifies_unstable, [1]);
        assert_eq!(f.ratio_range, Some(((2.0, 0), (2.0, 0))));
        assert_eq!(f.loop_gamma_star_range, (0.6, 0.6));
        assert_eq!(f.loop_certifies_unstable, 1);
        assert_eq!(f.proven_below, 2);
    }
}
