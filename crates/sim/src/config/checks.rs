//! The checks of a config's values that need more than one key, and the warnings of a
//! valid config (step size, robustness, connectivity, defaults that clash).

use super::*;

/// The checks of a config that know the engine's models (step sizes, directed graphs, warnings).
pub(crate) trait Checks {
    /// Rejects a divergence bound under which the formation error, its time sum (AUC) or its
    /// trial mean could overflow to ±inf: a state within `[−bound, bound]` bounds every
    /// deviation by `bound + max|p|`, so `V <= ½ N² n (2(bound + max|p|))²`.
    fn check_divergence_bound(&self, formation: &Formation) -> Result<(), ConfigError>;

    /// Warnings about a valid config: W-MSR on a graph that does not support its `F`, and a
    /// step size at which the attack-free update is unstable.
    /// The key of a stealthy attack (the main one or a scenario's), if any.
    fn stealthy_attack_key(&self) -> Option<String>;

    /// On a digraph: W-MSR's in-degree and (2F+1)-robustness conditions (exact with a
    /// witness pair of sets up to [`sosh_graph::robust::MAX_EXACT_DIGRAPH_NODES`] agents,
    /// the necessary conditions beyond) and the stability of the attack-free update
    /// `x ← (I − Δt L) x` with the directed Laplacian.
    fn digraph_warnings(&self, d: &Digraph) -> Vec<String>;

    fn warnings(&self, graph: &Graph, digraph: Option<&Digraph>) -> Vec<String>;

    fn undirected_warnings(&self, graph: &Graph) -> Vec<String>;
}

impl Checks for ExperimentConfig {
    fn check_divergence_bound(&self, formation: &Formation) -> Result<(), ConfigError> {
        let n = formation.n_agents() as f64;
        let dim = formation.dim() as f64;
        let p = formation
            .positions()
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let horizon = ((self.steps as f64 + 1.0) * self.dt).max(1.0);
        let factor = 2.0 * n * n * dim * horizon * self.trials as f64;
        let max_bound = (1e300 / factor).sqrt() - p;
        if max_bound.is_nan() || self.divergence_bound > max_bound {
            return Err(ConfigError::new(
                "divergence_bound",
                format!(
                    "{:e} lets the formation error overflow to infinity; must be <= {max_bound:.3e} for this config",
                    self.divergence_bound
                ),
            ));
        }
        Ok(())
    }

    fn stealthy_attack_key(&self) -> Option<String> {
        let stealthy = |a: &AttackSpec| a.kind == AttackKindSpec::Stealthy;
        if self.attack.as_ref().is_some_and(stealthy) {
            return Some("attack.kind".into());
        }
        let scenarios = self.detection.iter().flat_map(|d| d.scenario.iter());
        scenarios
            .enumerate()
            .find(|(_, sc)| sc.attack.as_ref().is_some_and(stealthy))
            .map(|(i, _)| format!("detection.scenario[{i}].attack.kind"))
    }

    fn digraph_warnings(&self, d: &Digraph) -> Vec<String> {
        let mut out = Vec::new();
        let n = d.n_nodes();
        for (i, m) in self.method.iter().enumerate() {
            let MethodSpec::Wmsr { f, .. } = m else {
                continue;
            };
            let need = 2 * f + 1;
            out.extend(starved_warning(
                i,
                *f,
                n,
                |a| d.in_degree(a),
                DIRECTED_WORDS,
            ));
            match sosh_graph::wmsr_check(d, *f) {
                Ok(check) => out.extend(check.warning().map(|w| format!("method[{i}].f: {w}"))),
                Err(_) => {
                    // Too large for the exact check: the necessary conditions.
                    if let Some((a, b)) = sosh_graph::necessary_robustness_violation(d, need) {
                        out.push(format!(
                            "method[{i}].f: the digraph is not (2F+1) = {need}-robust (no node of {a:?} nor of {b:?} has {need} in-neighbours outside its set), so W-MSR is not guaranteed to tolerate F = {f} attackers"
                        ));
                    }
                }
            }
        }
        // Double integrators: the spectral radius of every mode's 2×2 update, for the
        // eigenvalues of small digraphs (nothing is said beyond).
        if self.dynamics.kind == DynamicsKindSpec::Double {
            if let Some(k_v) = self.dynamics.k_v.filter(|_| n <= 300) {
                let worst = d
                    .laplacian()
                    .eigenvalues()
                    .ok()
                    .into_iter()
                    .flatten()
                    .filter(|z| z.re.hypot(z.im) > 1e-9)
                    .map(|z| {
                        let rho = crate::dynamics::double_integrator_radius_complex(
                            self.dt, k_v, z.re, z.im,
                        );
                        (rho, z)
                    })
                    .max_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((rho, z)) = worst.filter(|w| w.0 >= 1.0) {
                    out.push(format!(
                        "dynamics: the attack-free double-integrator update is unstable (spectral radius {rho:.6} at the eigenvalue λ = {:.6}{:+.6}i of the directed Laplacian; every mode needs 0 < Δt·k_v < 2 and a root of μ² − (2 − Δt·k_v − Δt²λ)μ + 1 − Δt·k_v inside the unit circle)",
                        z.re, z.im
                    ));
                }
            }
            return out;
        }
        // Stable iff |1 − Δt λ| < 1 for every eigenvalue λ ≠ 0 of L = D_in − A (λ = 0 is
        // the agreement). Eigenvalues for small digraphs; Gershgorin's discs (centre and
        // radius d_i) make Δt·d_max ≤ 1 enough, and nothing is said beyond.
        let dmax = d.max_in_degree() as f64;
        if n <= 300 && self.dt * dmax > 1.0 {
            let worst = d
                .laplacian()
                .eigenvalues()
                .ok()
                .into_iter()
                .flatten()
                .filter(|z| z.re.hypot(z.im) > 1e-9)
                .map(|z| ((1.0 - self.dt * z.re).hypot(self.dt * z.im), z))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((rate, z)) = worst.filter(|w| w.0 >= 1.0) {
                out.push(format!(
                    "dt: Δt = {}: |1 − Δt λ| = {rate:.6} >= 1 for the eigenvalue λ = {:.6}{:+.6}i of the directed Laplacian: the attack-free update is unstable",
                    self.dt, z.re, z.im
                ));
            }
        }
        out
    }

    fn warnings(&self, graph: &Graph, digraph: Option<&Digraph>) -> Vec<String> {
        match digraph {
            Some(d) => self.digraph_warnings(d),
            None => self.undirected_warnings(graph),
        }
    }

    fn undirected_warnings(&self, graph: &Graph) -> Vec<String> {
        let mut out = Vec::new();
        let n = graph.n_nodes();
        let robustness = std::cell::OnceCell::new();
        for (i, m) in self.method.iter().enumerate() {
            let MethodSpec::Wmsr { f, .. } = m else {
                continue;
            };
            let need = 2 * f + 1;
            out.extend(starved_warning(
                i,
                *f,
                n,
                |a| graph.degree(a),
                UNDIRECTED_WORDS,
            ));
            match robustness.get_or_init(|| sosh_graph::robustness(graph)) {
                Some(rob) if rob.r < need => {
                    let (a, b) = rob.witness.clone().unwrap_or_default();
                    out.push(format!(
                        "method[{i}].f: the graph is {}-robust, not (2F+1) = {need}-robust, so W-MSR is not guaranteed to tolerate F = {f} attackers (no node of {a:?} nor of {b:?} has {need} neighbours outside its set); the largest F it supports is {}",
                        rob.r,
                        rob.max_wmsr_f()
                    ));
                }
                Some(_) => {}
                None => {
                    // Too large for the exact check; (2F+1)-robust needs degree >= 2F+1.
                    if let Some(a) = (0..n).find(|&a| graph.degree(a) < need) {
                        out.push(format!(
                            "method[{i}].f: agent {a} has {} < 2F+1 = {need} neighbours, so the graph is not {need}-robust and W-MSR is not guaranteed to tolerate F = {f} attackers",
                            graph.degree(a)
                        ));
                    }
                }
            }
        }
        // Double integrators: the closed-form condition on λ_max (the eigenvalue for small
        // graphs, the Gershgorin bound 2 d_max beyond).
        let d = graph.max_degree() as f64;
        if let Some(k_v) = self
            .dynamics
            .k_v
            .filter(|_| self.dynamics.kind == DynamicsKindSpec::Double)
        {
            if d > 0.0 {
                let lambda = (n <= 300)
                    .then(|| graph.lambda_max().ok())
                    .flatten()
                    .unwrap_or(2.0 * d);
                out.extend(crate::dynamics::double_integrator_warning(
                    self.dt, k_v, lambda,
                ));
            }
            return out;
        }
        // Attack-free update x ← (I − Δt L) x is stable iff Δt < 2/λ_max(L); Gershgorin
        // bounds d_max + 1 <= λ_max <= 2 d_max spare the eigenvalues on large graphs.
        if d > 0.0 && self.dt >= 1.0 / d {
            // Should the eigensolver fail, the bound d_max + 1 decides.
            let exact = (n <= 300).then(|| graph.lambda_max().ok()).flatten();
            let lambda = if exact.is_some() {
                exact
            } else if self.dt >= 2.0 / (d + 1.0) {
                Some(d + 1.0)
            } else {
                None
            };
            if let Some(l) = lambda.filter(|l| self.dt >= 2.0 / l) {
                out.push(format!(
                    "dt: Δt = {} >= 2/λ_max(L) = {:.6}: the attack-free update is unstable",
                    self.dt,
                    2.0 / l
                ));
            }
        }
        out
    }
}

/// Before the listed graphs of `[network.switching]` are built: each has the agents of
/// `[graph]`, building them all fits the work limit and their link masks the memory limit.
pub(crate) fn check_switching_size(
    spec: &crate::spec::SwitchingSpec,
    graph: &Graph,
    limits: &Limits,
) -> Result<(), ConfigError> {
    let key = "network.switching.graphs";
    let n = graph.n_nodes();
    let mut pairs = 0.0;
    for (i, g) in spec.graphs.iter().enumerate() {
        let (nodes, _, build, _) = g.size();
        if nodes != n as f64 {
            return Err(ConfigError::new(
                format!("{key}[{i}]"),
                format!("every listed graph must have the agents of [graph], N = {n}, got {nodes}"),
            ));
        }
        pairs += build;
    }
    let work = if limits.work.is_nan() {
        Limits::default().work
    } else {
        limits.work
    };
    if pairs > work {
        return Err(ConfigError::new(
            key,
            format!(
                "building the listed graphs needs an estimated {pairs:.2e} pairs of work, above the limit of {work:.0e} (raise it with --max-work)"
            ),
        ));
    }
    let masks = spec.graphs.len() as f64 * graph.csr().1.len() as f64;
    let memory = if limits.memory_bytes.is_nan() {
        Limits::default().memory_bytes
    } else {
        limits.memory_bytes
    };
    if masks > memory {
        return Err(ConfigError::new(
            key,
            format!(
                "the link masks of {} graphs over {} links need {}, above the limit of {} (raise it with --max-memory-gb)",
                spec.graphs.len(),
                graph.csr().1.len(),
                human_bytes(masks),
                human_bytes(memory)
            ),
        ));
    }
    Ok(())
}

/// How [`starved_warning`] speaks of an agent's senders: for one agent, for several, and
/// the senders themselves.
type SenderWords = (&'static str, &'static str, &'static str);
const DIRECTED_WORDS: SenderWords = ("receives from", "receive from", "in-neighbours");
const UNDIRECTED_WORDS: SenderWords = ("has", "have", "neighbours");

/// W-MSR `method[i]` with `F = f` on `n` agents whose senders number `degree(a)`: the
/// warning for agents with at most 2F of them, whose links W-MSR may all trim.
fn starved_warning(
    i: usize,
    f: usize,
    n: usize,
    degree: impl Fn(usize) -> usize,
    (one, several, senders): SenderWords,
) -> Option<String> {
    let starved: Vec<usize> = (0..n).filter(|&a| degree(a) <= 2 * f).collect();
    if starved.is_empty() {
        None
    } else if starved.len() == n {
        Some(format!(
            "method[{i}].f: with F = {f} every agent {one} at most 2F = {} {senders}, so W-MSR may trim every link and the agents never move",
            2 * f
        ))
    } else {
        Some(format!(
            "method[{i}].f: with F = {f} agents {starved:?} {several} at most 2F = {} {senders}, so W-MSR may trim all their links",
            2 * f
        ))
    }
}
