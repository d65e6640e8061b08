//! The closed loop that the simulator runs under the SOSH pipeline with the nominal
//! hallucination (`sosh_nominal`) once its flags have settled, in the simulator's own state:
//! the true states and the beliefs that receivers hold about the neighbours they disconnected.
//!
//! Agent i uses, for each neighbour j, the held value β_ij: the broadcast y_j = x_j while the
//! link is trusted, and its belief h_ij once it has flagged j (paper, "Response Mechanism";
//! `sosh_mitigate::SoshPipeline` and the kernel of `sosh_sim`). Every step it updates
//!
//! ```text
//! x_i⁺  = x_i  − Δt Σ_{j∈N_i} (x_i − β_ij − d_ij)
//! h_ij⁺ = h_ij − Δt Σ_{l∈S_ij} (h_ij − β_il − d_jl),   S_ij = N_j ∩ (N_i ∪ {i}),  β_ii = x_i
//! ```
//!
//! the belief being j's nominal update (`sosh_detect::nominal_predict`) rolled out from the
//! values i held at the previous step, over the neighbours of j that i sees; the others are
//! taken as already in formation with j. The flagged agent itself is not touched: it runs its
//! own update on what it receives, and while every link out of an attacked agent is flagged its
//! spoofed broadcasts enter no update (only residual tests, which change nothing once the flags
//! are fixed). With the flagged set F fixed and no noise the loop is linear in the deviations
//! z = X − p and η_ij = h_ij − p_j:
//!
//! ```text
//! ξ⁺ = M ξ,   ξ = (z, η) ∈ ℝ^{(N + |F|) n}
//! ```
//!
//! M is row-stochastic (every row sums to 1; nonnegative for Δt ≤ 1/max(deg)), with no γ:
//! the nominal hallucination has no gain. The translation z = 1 ⊗ v, η = 1 ⊗ v is a fixed
//! direction (eigenvalue 1) that the formation error does not see; the rest is the quotient map
//! R in the coordinates (Uᵀz, e), U the orthonormal disagreement basis and e_ij = η_ij − z_j the
//! belief errors:
//!
//! ```text
//! R = [ Γ_e   G ]     Γ_e = Uᵀ Γ U  (the paper's nominal error dynamics),
//!     [ C     E ]     G = Δt Uᵀ (A_F ⊗ Iₙ): belief errors entering the receivers' updates,
//! ```
//!
//! E the belief errors' own dynamics (for one attacked agent a, E = diag(1 − Δt |S_ia|) ⊗ Iₙ)
//! and C the drive of the neighbours of j that i does not see, Δt Σ_{l∈N_j∖S_ij} (z_j − z_l).
//! ρ(R) is the per-step contraction of the formation error. On a complete graph C = 0, so
//! ρ(R) = max(|1 − NΔt|, |1 − (N − 1)Δt|) and exact beliefs (e = 0) stay exact. Eigenvalue 1 of
//! R has multiplicity (c − 1) n, c the number of components of the graph without the flagged
//! agents: each component, with the beliefs its agents hold, agrees on its own.
//!
//! The paper's bound evaluated on it, as for [`crate::OracleLoop`]: R = R₀ + g G with R₀ the
//! block-triangular part (ρ(R₀) = max(ρ(Γ_e), ρ(E))) and the hallucination's error injected with
//! gain g = 1. With R₀ᵀQ₀R₀ − Q₀ = −αI the paper's form certifies g < √(α/λ_max(Q₀))/‖G‖₂
//! (cross term dropped: not a proof); keeping it, g < (1 − √(1 − α/λ_max(Q₀)))/(√κ(Q₀)‖G‖₂).

use faer::Mat;

use crate::StabilityError;
use crate::certificate::{Certificate, certify, injection_bounds};
use crate::network::Network;
use crate::spectral::{spectral_norm, spectral_radius};

/// Distance to 1 below which an eigenvalue of R counts as a marginal (undamped) mode.
const MARGINAL: f64 = 1e-8;

/// The pipeline's closed loop (nominal hallucination) of one network, step size and set of
/// flagged links.
#[derive(Debug, Clone)]
pub struct PipelineLoop {
    /// Flagged links (receiver i, sender j), sorted; belief block k belongs to `links[k]`.
    links: Vec<(usize, usize)>,
    /// Neighbour lists (sorted).
    neighbours: Vec<Vec<usize>>,
    /// Per link: S_ij, the neighbours of j that i sees (i itself included).
    seen: Vec<Vec<usize>>,
    /// M in (z, η).
    matrix: Mat<f64>,
    /// R in (Uᵀz, e).
    reduced: Mat<f64>,
    /// Rows of R that belong to the formation part (Uᵀz): (N − 1) n.
    formation_dim: usize,
    n_agents: usize,
    dim: usize,
    dt: f64,
}

/// Spectral facts of the pipeline's loop and the paper's bound applied to it.
#[derive(Debug, Clone)]
pub struct PipelineReport {
    /// ρ(R): the per-step contraction of the formation error after the flags have settled.
    pub rho: f64,
    /// ρ(M) on the full state (z, η), translation included (1 within the step-size limit).
    pub rho_full: f64,
    /// Eigenvalues of R equal to 1 (within 1e-8): formation modes that never decay,
    /// (c − 1) n for c components of the graph without the flagged agents.
    pub marginal_modes: usize,
    /// λ_max(Q) of RᵀQR − Q = −αI when R is Schur: a Lyapunov certificate of the loop's
    /// formation error (`None` otherwise).
    pub lyapunov: Option<Certificate>,
    /// ρ(Γ_e), the nominal loop's error dynamics (the paper's).
    pub rho_nominal: f64,
    /// ρ(E), the belief errors' own dynamics.
    pub rho_beliefs: f64,
    /// ‖G‖₂, the injection of belief errors into the formation.
    pub injection_norm: f64,
    /// The paper's condition in the loop's terms: gains g < √(α/λ_max(Q₀))/‖G‖₂ with
    /// R₀ᵀQ₀R₀ − Q₀ = −αI, the cross term dropped (not a proof). The loop runs g = 1.
    pub gain_cert_paper_form: Option<f64>,
    /// A proven sufficient condition on g, the cross term kept:
    /// g < (1 − √(1 − α/λ_max(Q₀)))/(√κ(Q₀)‖G‖₂).
    pub gain_cert_cross_term: Option<f64>,
}

impl PipelineReport {
    /// Whether the paper's form certifies the loop (g = 1 below its bound).
    pub fn certified_paper_form(&self) -> Option<bool> {
        self.gain_cert_paper_form.map(|g| 1.0 < g)
    }

    /// Whether the proven bound certifies the loop (g = 1 below it).
    pub fn certified_cross_term(&self) -> Option<bool> {
        self.gain_cert_cross_term.map(|g| 1.0 < g)
    }
}

impl PipelineLoop {
    /// The loop of `network` at step size `dt` in which receiver i holds a belief about sender
    /// j for every `(i, j)` of `flagged` (each a link of the graph; order and repeats do not
    /// matter) and uses the broadcast of every other neighbour. It is the simulator's loop
    /// while these links stay flagged, every link out of an attacked agent is among them and
    /// there is no noise.
    pub fn new(
        network: &Network,
        dt: f64,
        flagged: &[(usize, usize)],
    ) -> Result<Self, StabilityError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StabilityError::InvalidParameter {
                name: "dt",
                reason: format!("must be finite and > 0, got {dt}"),
            });
        }
        let (n_agents, dim) = (network.n_agents(), network.dim());
        let neighbours: Vec<Vec<usize>> = (0..n_agents)
            .map(|i| network.graph().neighbors(i).to_vec())
            .collect();
        let mut links = flagged.to_vec();
        links.sort_unstable();
        links.dedup();
        for &(i, j) in &links {
            for a in [i, j] {
                if a >= n_agents {
                    return Err(StabilityError::AgentOutOfRange { agent: a, n_agents });
                }
            }
            if neighbours[i].binary_search(&j).is_err() {
                return Err(StabilityError::InvalidParameter {
                    name: "flagged",
                    reason: format!("({i}, {j}) is not a link of the graph"),
                });
            }
        }
        let seen: Vec<Vec<usize>> = links
            .iter()
            .map(|&(i, j)| {
                neighbours[j]
                    .iter()
                    .copied()
                    .filter(|&l| l == i || neighbours[i].binary_search(&l).is_ok())
                    .collect()
            })
            .collect();
        let mut lp = Self {
            links,
            neighbours,
            seen,
            matrix: Mat::zeros(0, 0),
            reduced: Mat::zeros(0, 0),
            formation_dim: (n_agents - 1) * dim,
            n_agents,
            dim,
            dt,
        };
        lp.matrix = lp.build_matrix();
        lp.reduced = lp.build_reduced(network);
        Ok(lp)
    }

    /// The loop in which every neighbour of each agent of `flagged_agents` has flagged it (the
    /// pipeline after it has detected every attacked agent on every link, and nothing else).
    pub fn disconnecting(
        network: &Network,
        dt: f64,
        flagged_agents: &[usize],
    ) -> Result<Self, StabilityError> {
        let n_agents = network.n_agents();
        let mut links = Vec::new();
        for &a in flagged_agents {
            if a >= n_agents {
                return Err(StabilityError::AgentOutOfRange { agent: a, n_agents });
            }
            links.extend(network.graph().neighbors(a).iter().map(|&i| (i, a)));
        }
        Self::new(network, dt, &links)
    }

    /// The flagged links (receiver, sender), sorted: the order of the belief blocks.
    pub fn links(&self) -> &[(usize, usize)] {
        &self.links
    }

    /// S_ij of each flagged link: the neighbours of j that i sees (i itself included).
    pub fn seen(&self) -> &[Vec<usize>] {
        &self.seen
    }

    /// Dimension (N + |F|) n of the full state (z, η).
    pub fn state_dim(&self) -> usize {
        (self.n_agents + self.links.len()) * self.dim
    }

    /// The linear map M of ξ = (z, η) (see the module docs).
    pub fn matrix(&self) -> &Mat<f64> {
        &self.matrix
    }

    /// The quotient map R of (Uᵀz, e): formation error and belief errors.
    pub fn reduced(&self) -> &Mat<f64> {
        &self.reduced
    }

    fn link_index(&self, i: usize, j: usize) -> Option<usize> {
        self.links.binary_search(&(i, j)).ok()
    }

    /// Row/column of the first coordinate of agent `i` (`Ok`) or of belief `k` (`Err`).
    fn block(&self, at: Result<usize, usize>) -> usize {
        match at {
            Ok(i) => i * self.dim,
            Err(k) => (self.n_agents + k) * self.dim,
        }
    }

    /// Where receiver i's held value of `l` lives: its own state, a belief, or l's state.
    fn held(&self, i: usize, l: usize) -> Result<usize, usize> {
        if l == i {
            return Ok(i);
        }
        match self.link_index(i, l) {
            Some(k) => Err(k),
            None => Ok(l),
        }
    }

    fn build_matrix(&self) -> Mat<f64> {
        let (d, dt) = (self.dim, self.dt);
        let s = self.state_dim();
        let mut m = Mat::<f64>::zeros(s, s);
        let mut add = |row: usize, col: usize, v: f64| {
            for c in 0..d {
                m[(row + c, col + c)] += v;
            }
        };
        for (i, list) in self.neighbours.iter().enumerate() {
            let r = self.block(Ok(i));
            add(r, r, 1.0 - dt * list.len() as f64);
            for &j in list {
                add(r, self.block(self.held(i, j)), dt);
            }
        }
        for (k, (&(i, _), seen)) in self.links.iter().zip(&self.seen).enumerate() {
            let r = self.block(Err(k));
            add(r, r, 1.0 - dt * seen.len() as f64);
            for &l in seen {
                add(r, self.block(self.held(i, l)), dt);
            }
        }
        m
    }

    /// R = W T M T⁻¹ W⁺ with T: (z, η) ↦ (z, e) and W = blockdiag(Uᵀ, I).
    fn build_reduced(&self, network: &Network) -> Mat<f64> {
        let d = self.dim;
        let (nz, s) = (self.n_agents * d, self.state_dim());
        // T = [I 0; −S I], T⁻¹ = [I 0; S I], S selecting each link's sender.
        let t = |sign: f64| {
            let mut t = Mat::<f64>::identity(s, s);
            for (k, &(_, j)) in self.links.iter().enumerate() {
                for c in 0..d {
                    t[(nz + k * d + c, j * d + c)] = sign;
                }
            }
            t
        };
        let m_ze = t(-1.0) * &self.matrix * t(1.0);
        let u = network.disagreement_basis();
        let nd = self.formation_dim;
        let r_dim = nd + (s - nz);
        let mut w = Mat::<f64>::zeros(r_dim, s);
        let mut w_plus = Mat::<f64>::zeros(s, r_dim);
        for r in 0..nz {
            for c in 0..nd {
                w[(c, r)] = u[(r, c)];
                w_plus[(r, c)] = u[(r, c)];
            }
        }
        for k in 0..s - nz {
            w[(nd + k, nz + k)] = 1.0;
            w_plus[(nz + k, nd + k)] = 1.0;
        }
        w * m_ze * w_plus
    }

    /// G, the belief-error columns of R's formation rows (and R₀ = R − G).
    fn injection(&self) -> Mat<f64> {
        let (nd, r) = (self.formation_dim, self.reduced.nrows());
        Mat::from_fn(r, r, |a, b| {
            if a < nd && b >= nd {
                self.reduced[(a, b)]
            } else {
                0.0
            }
        })
    }

    /// One step of the simulator's update in absolute coordinates: true states `x` (N n),
    /// beliefs `h` (|F| n, in the order of [`PipelineLoop::links`]) and formation `p` (N n).
    /// It computes the rule's sums literally, not through M.
    ///
    /// # Panics
    /// If a slice has the wrong length.
    pub fn step(&self, x: &[f64], h: &[f64], p: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d = self.dim;
        assert_eq!(x.len(), self.n_agents * d, "state length");
        assert_eq!(p.len(), x.len(), "formation length");
        assert_eq!(h.len(), self.links.len() * d, "belief length");
        let value = |at: Result<usize, usize>| -> &[f64] {
            match at {
                Ok(i) => &x[i * d..(i + 1) * d],
                Err(k) => &h[k * d..(k + 1) * d],
            }
        };
        let mut x_next = x.to_vec();
        for (i, list) in self.neighbours.iter().enumerate() {
            for c in 0..d {
                let xi = x[i * d + c];
                let u: f64 = list
                    .iter()
                    .map(|&j| xi - value(self.held(i, j))[c] - (p[i * d + c] - p[j * d + c]))
                    .sum();
                x_next[i * d + c] = xi - self.dt * u;
            }
        }
        let mut h_next = h.to_vec();
        for (k, (&(i, j), seen)) in self.links.iter().zip(&self.seen).enumerate() {
            for c in 0..d {
                let hk = h[k * d + c];
                let u: f64 = seen
                    .iter()
                    .map(|&l| hk - value(self.held(i, l))[c] - (p[j * d + c] - p[l * d + c]))
                    .sum();
                h_next[k * d + c] = hk - self.dt * u;
            }
        }
        (x_next, h_next)
    }

    /// The deviation ξ = (x − p, h − p_sender) of absolute states and beliefs.
    pub fn deviation(&self, x: &[f64], h: &[f64], p: &[f64]) -> Vec<f64> {
        let d = self.dim;
        let mut xi: Vec<f64> = x.iter().zip(p).map(|(x, p)| x - p).collect();
        for (k, &(_, j)) in self.links.iter().enumerate() {
            xi.extend((0..d).map(|c| h[k * d + c] - p[j * d + c]));
        }
        xi
    }

    /// M ξ.
    pub fn apply(&self, xi: &[f64]) -> Vec<f64> {
        let m = &self.matrix;
        assert_eq!(xi.len(), m.ncols(), "state length");
        (0..m.nrows())
            .map(|r| (0..m.ncols()).map(|c| m[(r, c)] * xi[c]).sum())
            .collect()
    }

    /// ρ(R), the per-step contraction of the formation error.
    pub fn rho(&self) -> Result<f64, StabilityError> {
        spectral_radius(self.reduced.as_ref())
    }

    /// The analysis: radii, marginal modes, the Lyapunov certificate of R and the paper's bound
    /// on the belief errors' injection, with Lyapunov scale `alpha`.
    pub fn report(&self, alpha: f64) -> Result<PipelineReport, StabilityError> {
        let r = &self.reduced;
        let eig = r.as_ref().eigenvalues().map_err(|e| {
            StabilityError::Eigen(format!(
                "eigenvalues of the pipeline loop's {n}x{n} matrix: the eigensolver failed ({e:?})",
                n = r.nrows()
            ))
        })?;
        let rho = eig.iter().map(|z| z.re.hypot(z.im)).fold(0.0, f64::max);
        let marginal_modes = eig
            .iter()
            .filter(|z| (z.re - 1.0).hypot(z.im) < MARGINAL)
            .count();
        let lyapunov = if rho < 1.0 - MARGINAL {
            Some(certify(r.as_ref(), alpha)?)
        } else {
            None
        };
        let nd = self.formation_dim;
        let block =
            |lo: usize, hi: usize| Mat::from_fn(hi - lo, hi - lo, |a, b| r[(lo + a, lo + b)]);
        let rho_nominal = spectral_radius(block(0, nd).as_ref())?;
        let rho_beliefs = spectral_radius(block(nd, r.nrows()).as_ref())?;
        let g = self.injection();
        let injection_norm = spectral_norm(g.as_ref())?;
        let r0 = r - &g;
        let (paper, cross) = if rho_nominal.max(rho_beliefs) < 1.0 {
            injection_bounds(r0.as_ref(), injection_norm, alpha)?
        } else {
            (None, None)
        };
        Ok(PipelineReport {
            rho,
            rho_full: spectral_radius(self.matrix.as_ref())?,
            marginal_modes,
            lyapunov,
            rho_nominal,
            rho_beliefs,
            injection_norm,
            gain_cert_paper_form: paper,
            gain_cert_cross_term: cross,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn complete(n: usize) -> Network {
        let edges: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect();
        Network::from_edges(n, &edges, 2).unwrap()
    }

    fn pseudo(len: usize, seed: f64) -> Vec<f64> {
        (0..len).map(|k| (k as f64 * 0.7 + seed).sin()).collect()
    }

    /// M applied to the deviation is the literal step, on a graph where i does not see every
    /// neighbour of j and with an honest agent flagged by one receiver only.
    #[test]
    fn matrix_is_the_step() {
        let net = Network::from_edges(
            6,
            &[(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (0, 3)],
            2,
        )
        .unwrap();
        let lp = PipelineLoop::new(&net, 0.1, &[(1, 0), (5, 0), (3, 0), (2, 3)]).unwrap();
        assert_eq!(lp.links(), [(1, 0), (2, 3), (3, 0), (5, 0)]);
        let (x, p, h) = (pseudo(12, 0.1), pseudo(12, 2.0), pseudo(8, 5.0));
        let (xn, hn) = lp.step(&x, &h, &p);
        let want = lp.deviation(&xn, &hn, &p);
        let got = lp.apply(&lp.deviation(&x, &h, &p));
        for (a, b) in want.iter().zip(&got) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
        // Row-stochastic.
        let m = lp.matrix();
        for r in 0..m.nrows() {
            let s: f64 = (0..m.ncols()).map(|c| m[(r, c)]).sum();
            assert!((s - 1.0).abs() < 1e-14);
        }
        assert!(PipelineLoop::new(&net, 0.1, &[(1, 3)]).is_err());
        assert!(PipelineLoop::new(&net, 0.1, &[(1, 9)]).is_err());
    }

    /// On K_N with one flagged agent: ρ(R) = max(|1 − NΔt|, |1 − (N − 1)Δt|), the formation
    /// block is Γ_e, E = (1 − (N − 1)Δt) I, ‖G‖ = Δt, and every mode is damped.
    #[test]
    fn complete_graph_closed_forms() {
        for (n, dt) in [(5, 0.05), (5, 0.38), (7, 0.1)] {
            let lp = PipelineLoop::disconnecting(&complete(n), dt, &[2]).unwrap();
            let r = lp.report(1.0).unwrap();
            let nf = n as f64;
            let want = (1.0 - nf * dt).abs().max((1.0 - (nf - 1.0) * dt).abs());
            assert!((r.rho - want).abs() < 1e-12, "{n} {dt}: {}", r.rho);
            assert!((r.rho_nominal - (1.0 - nf * dt).abs()).abs() < 1e-12);
            assert!((r.rho_beliefs - (1.0 - (nf - 1.0) * dt).abs()).abs() < 1e-12);
            assert!((r.injection_norm - dt).abs() < 1e-12);
            assert!((r.rho_full - 1.0).abs() < 1e-12);
            assert_eq!(r.marginal_modes, 0);
            assert!(r.lyapunov.unwrap().residual < 1e-10);
        }
    }

    /// One flagged agent a: E = diag(1 − Δt |S_ia|) ⊗ Iₙ, the formation block is Γ_e, and
    /// C = 0 exactly when every receiver sees all of a's other neighbours (complete graph).
    #[test]
    fn belief_blocks_in_closed_form() {
        let chorded = Network::from_edges(
            6,
            &[(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (0, 3)],
            2,
        )
        .unwrap();
        for (net, dt, sparse) in [(&chorded, 0.1, true), (&complete(5), 0.05, false)] {
            let lp = PipelineLoop::disconnecting(net, dt, &[0]).unwrap();
            let r = lp.reduced();
            let nd = lp.formation_dim;
            let gamma_e = {
                let u = net.disagreement_basis();
                u.transpose() * net.nominal_closed_loop(dt) * &u
            };
            for a in 0..nd {
                for b in 0..nd {
                    assert!((r[(a, b)] - gamma_e[(a, b)]).abs() < 1e-14);
                }
            }
            for (k, seen) in lp.seen().iter().enumerate() {
                for c in 0..2 {
                    let row = nd + 2 * k + c;
                    for col in nd..r.ncols() {
                        let want = if col == row {
                            1.0 - dt * seen.len() as f64
                        } else {
                            0.0
                        };
                        assert!((r[(row, col)] - want).abs() < 1e-14, "E[{row}, {col}]");
                    }
                }
            }
            let c_norm: f64 = (nd..r.nrows())
                .flat_map(|a| (0..nd).map(move |b| (a, b)))
                .map(|(a, b)| r[(a, b)].abs())
                .sum();
            assert_eq!(c_norm > 1e-12, sparse, "C = {c_norm}");
        }
        // On the chorded cycle no receiver of agent 0 sees another of its neighbours.
        let lp = PipelineLoop::disconnecting(&chorded, 0.1, &[0]).unwrap();
        assert_eq!(lp.seen(), [vec![1], vec![3], vec![5]]);
    }

    /// The marginal modes are (c − 1) n for c components of the graph without the flagged
    /// agents: the hub of a star and the middle of a path cut the formation into pieces.
    #[test]
    fn cut_vertices_leave_undamped_modes() {
        let star = Network::from_edges(5, &[(0, 1), (0, 2), (0, 3), (0, 4)], 2).unwrap();
        let path = Network::from_edges(5, &[(0, 1), (1, 2), (2, 3), (3, 4)], 2).unwrap();
        for (net, a, c) in [(&star, 0, 4), (&star, 1, 1), (&path, 2, 2), (&path, 0, 1)] {
            let r = PipelineLoop::disconnecting(net, 0.05, &[a])
                .unwrap()
                .report(1.0)
                .unwrap();
            assert_eq!(r.marginal_modes, (c - 1) * 2, "agent {a}");
            assert_eq!(r.lyapunov.is_none(), c > 1);
            // The proven bound never certifies an undamped loop.
            if c > 1 {
                assert!(r.certified_cross_term() != Some(true));
            }
        }
    }
}
