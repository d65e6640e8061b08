//! The trial loop through the per-agent rules (or a method's step rule): what the links
//! carry, what arrives, each agent's control and detection record, the integration.

use super::*;

/// The trial loop through the rules; returns the outcome and the last state. It checks
/// `stop` before every step and ends there once it is set (the outcome is then incomplete:
/// the caller discards it).
#[allow(clippy::too_many_arguments)]
pub(crate) fn simulate_rules_until(
    exp: &Experiment,
    mitigation: &dyn Mitigation,
    method: usize,
    trial: usize,
    setup: TrialSetup,
    observer: &mut dyn FnMut(usize, usize, &[LinkStatus]),
    recorder: &mut dyn FnMut(&StepView<'_>),
    stop: Option<&AtomicBool>,
) -> (TrialOutcome, Vec<f64>) {
    let g = &exp.graph;
    let f = &exp.formation;
    let n = g.n_nodes();
    let dim = f.dim();
    let dt = exp.config.dt;
    let steps = exp.config.steps;
    let bound = exp.config.divergence_bound;
    let (offsets, targets) = g.csr();
    let mut noise = setup.noise(exp);
    let attack = &setup.attack;
    let mut x = setup.x0;
    let mut wire = Wire::new(exp, attack);
    let mut arrival = Arrivals {
        // What the links deliver (loss, delays, denial of service).
        delivery: Delivery::new(
            exp.network,
            &exp.graph,
            (exp.formation.dim(), exp.config.seed),
            attack,
            trial,
        ),
        // A switching or proximity network marks links absent, over what was delivered.
        marks: Marks::new(exp, trial, dim),
        buf: Vec::new(),
    };

    let desired = desired_displacements(exp);
    // A method's step rule, when it has one, replaces its per-agent rules.
    let mut step_rule = mitigation.step_rule(&StepContext {
        graph: g,
        formation: f,
        dt,
        trial,
    });
    let mut rules: Vec<AgentRule> = if step_rule.is_some() {
        Vec::new()
    } else {
        agent_rules(exp, mitigation)
    };
    let mut control = Control::new(exp, step_rule.is_some());

    let attackers = attack.agents().to_vec();
    let mut tally = Tally::new(exp, attack);

    let mut received = vec![0.0; targets.len() * dim];
    let mut next = vec![0.0; n * dim];
    let mut attacked = vec![false; n];
    let mut curve = Vec::with_capacity(steps + 1);
    let mut diverged_at = None;

    for k in 0..=steps {
        let v = formation_error(&x, f);
        curve.push(v);
        if k == steps || stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            break;
        }
        noise.draw_step();
        for (a, flag) in attacked.iter_mut().enumerate() {
            *flag = attack.is_active(a, k);
        }
        wire.step(k, &x, &noise, offsets, targets, &mut received);
        let arrivals = arrival.step(k, exp, attack, &x, &mut received);
        let truth = Truth {
            states: &x,
            attacked: &attacked,
        };
        let inputs = RuleInputs {
            k,
            offsets,
            targets,
            x: &x,
            received: &received,
            desired: &desired,
            arrivals,
            truth,
        };
        if let Some(rule) = step_rule.as_mut() {
            control.step_rule(rule, &inputs, &mut next);
        }
        for (i, rule) in rules.iter_mut().enumerate() {
            control.agent_rule(i, rule, &inputs, &mut next);
            let status = rule.links();
            if !status.is_empty() {
                observer(k, i, status);
                tally.record(k, i, status, offsets[i], &attacked, attack);
            }
        }
        recorder(&StepView {
            k,
            v,
            states: &x,
            received: &received,
            rules: &rules,
        });
        if let Some(w) = noise.process() {
            for (v, e) in next.iter_mut().zip(w) {
                *v += e;
            }
        }
        std::mem::swap(&mut x, &mut next);
        if x.iter().any(|v| !v.is_finite() || v.abs() > bound) {
            diverged_at = Some(k + 1);
            break;
        }
    }
    let detecting = rules.iter().any(|r| !r.links().is_empty());
    if !detecting {
        tally.detections.clear();
    }
    let out = TrialOutcome {
        method,
        trial,
        curve,
        diverged_at,
        attackers,
        flags: tally.flags,
        detections: tally.detections,
        alarms: tally.alarms,
    };
    (out, x)
}

/// Desired displacements per directed link, laid out like the CSR neighbour lists: the
/// public setup an `AgentView` carries.
fn desired_displacements(exp: &Experiment) -> Vec<f64> {
    let (g, f) = (&exp.graph, &exp.formation);
    let dim = f.dim();
    let (offsets, targets) = g.csr();
    let mut desired = vec![0.0; targets.len() * dim];
    for i in 0..g.n_nodes() {
        for l in offsets[i]..offsets[i + 1] {
            f.displacement_into(i, targets[l], &mut desired[l * dim..(l + 1) * dim]);
        }
    }
    desired
}

/// One rule per agent of `mitigation`.
fn agent_rules(exp: &Experiment, mitigation: &dyn Mitigation) -> Vec<AgentRule> {
    (0..exp.graph.n_nodes())
        .map(|agent| {
            mitigation.agent_rule(&AgentContext {
                agent,
                graph: &exp.graph,
                digraph: exp
                    .directed
                    .as_ref()
                    .map(crate::directed::Directed::digraph),
                formation: &exp.formation,
                dt: exp.config.dt,
            })
        })
        .collect()
}

/// What the links carry: the honest broadcasts `y_j = x_j + v_j`, what the attack makes of
/// them (its memory of earlier broadcasts, a stealthy attacker's state) and, when what an
/// agent sends does not depend on who receives it, each agent's sent value.
struct Wire<'a> {
    attack: &'a Attack,
    attackers: Vec<usize>,
    memory: AttackMemory,
    stealth: Option<Stealth>,
    honest: Vec<f64>,
    per_sender: bool,
    sent: Vec<f64>,
    dim: usize,
    dt: f64,
}

impl<'a> Wire<'a> {
    fn new(exp: &Experiment, attack: &'a Attack) -> Self {
        let (n, dim) = (exp.graph.n_nodes(), exp.formation.dim());
        let per_sender = !attack.depends_on_receiver() && dim > 0;
        Self {
            attack,
            attackers: attack.agents().to_vec(),
            memory: AttackMemory::new(attack, dim),
            stealth: Stealth::new(exp, attack),
            honest: vec![0.0; n * dim],
            per_sender,
            sent: vec![0.0; if per_sender { n * dim } else { 0 }],
            dim,
            dt: exp.config.dt,
        }
    }

    /// Step `k`'s value on every link into `received`, from the true states `x`.
    fn step(
        &mut self,
        k: usize,
        x: &[f64],
        noise: &TrialNoise,
        offsets: &[usize],
        targets: &[usize],
        received: &mut [f64],
    ) {
        let dim = self.dim;
        // Honest broadcasts y_j = x_j + v_j (no addition at all when noise-free).
        self.honest.copy_from_slice(x);
        if let Some(v) = noise.broadcast() {
            for (h, e) in self.honest.iter_mut().zip(v) {
                *h += e;
            }
        }
        let honest = &self.honest;
        self.memory.record(k, |j| &honest[j * dim..(j + 1) * dim]);
        let broadcasts = Broadcasts {
            attack: self.attack,
            memory: &self.memory,
            noise,
            attackers: &self.attackers,
            dim,
        };
        if self.per_sender {
            broadcasts.per_sender(k, &self.honest, &mut self.sent, targets, received);
        } else {
            broadcasts.per_link(k, &self.honest, offsets, targets, received);
        }
        if let Some(st) = self.stealth.as_mut() {
            st.apply(k, self.attack, self.dt, &self.honest, received);
        }
    }
}

/// What the attack makes of the honest broadcasts on each link.
struct Broadcasts<'a> {
    attack: &'a Attack,
    memory: &'a AttackMemory,
    noise: &'a TrialNoise,
    attackers: &'a [usize],
    dim: usize,
}

impl Broadcasts<'_> {
    /// What an agent sends does not depend on who receives it: the attacked agents'
    /// broadcasts once into `sent`, then every link copies its sender's (the values of
    /// [`Self::per_link`], without a call per link).
    fn per_sender(
        &self,
        k: usize,
        honest: &[f64],
        sent: &mut [f64],
        targets: &[usize],
        received: &mut [f64],
    ) {
        let dim = self.dim;
        sent.copy_from_slice(honest);
        for &j in self.attackers {
            self.attack.received_in(
                j,
                j,
                k,
                &honest[j * dim..(j + 1) * dim],
                self.memory,
                self.noise.injected(j),
                &mut sent[j * dim..(j + 1) * dim],
            );
        }
        match dim {
            1 => gather::<1>(received, sent, targets),
            2 => gather::<2>(received, sent, targets),
            3 => gather::<3>(received, sent, targets),
            _ => {
                for (r, &j) in received.chunks_exact_mut(dim).zip(targets) {
                    r.copy_from_slice(&sent[j * dim..(j + 1) * dim]);
                }
            }
        }
    }

    /// Each link's value from its receiver's point of view.
    fn per_link(
        &self,
        k: usize,
        honest: &[f64],
        offsets: &[usize],
        targets: &[usize],
        received: &mut [f64],
    ) {
        let dim = self.dim;
        for i in 0..offsets.len() - 1 {
            for l in offsets[i]..offsets[i + 1] {
                let j = targets[l];
                self.attack.received_in(
                    j,
                    i,
                    k,
                    &honest[j * dim..(j + 1) * dim],
                    self.memory,
                    self.noise.injected(j),
                    &mut received[l * dim..(l + 1) * dim],
                );
            }
        }
    }
}

/// A switching or proximity network's marks on the links, and per link the last value
/// that arrived while it was in the graph.
struct Marks<'a> {
    switching: Option<crate::topology::SwitchingState<'a>>,
    proximity: Option<crate::proximity::ProximityTopology>,
    marked: Vec<sosh_mitigate::Arrival>,
    in_last: Vec<f64>,
    dim: usize,
}

impl<'a> Marks<'a> {
    /// `None` on a network that neither switches nor follows proximity.
    fn new(exp: &'a Experiment, trial: usize, dim: usize) -> Option<Self> {
        let switching = exp
            .switching
            .as_deref()
            .map(|s| s.trial(exp.config.seed, trial));
        let proximity = exp
            .network
            .proximity
            .map(|rule| crate::proximity::ProximityTopology::new(rule, dim));
        if switching.is_none() && proximity.is_none() {
            return None;
        }
        let links = exp.graph.csr().1.len();
        Some(Self {
            switching,
            proximity,
            marked: vec![sosh_mitigate::Arrival::Fresh; links],
            in_last: vec![0.0; links * dim],
            dim,
        })
    }

    /// Step `k`'s marks over what arrived (`arrivals`, empty: all fresh), given the true
    /// states `x`. Where nothing arrived (a link out of the graph, or a lost message on one
    /// in it) `received` holds the last value that arrived while the link was in.
    fn apply(
        &mut self,
        k: usize,
        arrivals: &[sosh_mitigate::Arrival],
        x: &[f64],
        offsets: &[usize],
        targets: &[usize],
        received: &mut [f64],
    ) -> &[sosh_mitigate::Arrival] {
        if arrivals.is_empty() {
            self.marked.fill(sosh_mitigate::Arrival::Fresh);
        } else {
            self.marked.copy_from_slice(arrivals);
        }
        if let Some(sw) = self.switching.as_mut() {
            sw.mark(k, &mut self.marked);
        }
        if let Some(p) = self.proximity.as_mut() {
            p.apply(x, offsets, targets, &mut self.marked);
        }
        if k == 0 {
            self.in_last.copy_from_slice(received);
        }
        let dim = self.dim;
        for (l, a) in self.marked.iter().enumerate() {
            let row = l * dim..(l + 1) * dim;
            if *a == sosh_mitigate::Arrival::Fresh {
                self.in_last[row.clone()].copy_from_slice(&received[row]);
            } else {
                received[row.clone()].copy_from_slice(&self.in_last[row]);
            }
        }
        &self.marked
    }
}

/// What arrives on each link: delivered (or not), a digraph's missing arcs, and a switching
/// or proximity network's marks.
struct Arrivals<'a> {
    delivery: Option<Delivery>,
    marks: Option<Marks<'a>>,
    buf: Vec<sosh_mitigate::Arrival>,
}

impl Arrivals<'_> {
    /// Step `k`'s arrivals (empty: all fresh), holding in `received` what a silent link
    /// shows instead.
    fn step<'s>(
        &'s mut self,
        k: usize,
        exp: &'s Experiment,
        attack: &Attack,
        x: &[f64],
        received: &mut [f64],
    ) -> &'s [sosh_mitigate::Arrival] {
        let (offsets, targets) = exp.graph.csr();
        let delivered: &[sosh_mitigate::Arrival] = match self.delivery.as_mut() {
            Some(d) => d.deliver(k, attack, offsets, targets, received),
            None => &[],
        };
        // A digraph's missing arcs are absent at every step.
        let arrivals = crate::directed::arrivals(exp.directed.as_ref(), delivered, &mut self.buf);
        match self.marks.as_mut() {
            Some(m) => m.apply(k, arrivals, x, offsets, targets, received),
            None => arrivals,
        }
    }
}

/// A trial's detection record: first detections, flag events and alarm counts.
struct Tally {
    detections: Vec<Detection>,
    flags: Vec<FlagEvent>,
    alarms: AlarmCounts,
    /// Per link whether it was flagged at the last step.
    was_flagged: Vec<bool>,
}

impl Tally {
    fn new(exp: &Experiment, attack: &Attack) -> Self {
        Self {
            detections: new_detections(exp, attack),
            flags: Vec::new(),
            alarms: AlarmCounts::default(),
            was_flagged: vec![false; exp.graph.csr().1.len()],
        }
    }

    /// Agent `i`'s link statuses at step `k` (its links from CSR link `first`).
    fn record(
        &mut self,
        k: usize,
        i: usize,
        status: &[LinkStatus],
        first: usize,
        attacked: &[bool],
        attack: &Attack,
    ) {
        let (mut tested, mut false_alarm) = (false, false);
        for (s, st) in status.iter().enumerate() {
            let l = first + s;
            let j = st.neighbor;
            if st.tested && !attacked[j] {
                tested = true;
                self.alarms.link_tests += 1;
                if st.alarm {
                    false_alarm = true;
                    self.alarms.false_alarms += 1;
                }
            }
            if st.flagged && !self.was_flagged[l] {
                self.flags.push(FlagEvent {
                    step: k,
                    agent: i,
                    neighbor: j,
                    attacked: attacked[j],
                });
            }
            self.was_flagged[l] = st.flagged;
            if st.flagged && k >= attack.start() {
                for d in self.detections.iter_mut() {
                    if d.attacker == j && d.observer == i && d.detected_at.is_none() {
                        d.detected_at = Some(k);
                    }
                }
            }
        }
        self.alarms.agent_steps += u64::from(tested);
        self.alarms.agent_false_alarm_steps += u64::from(false_alarm);
        if !attack.agents().is_empty() && k < attack.start() {
            self.alarms.pre_onset_agent_steps += u64::from(tested);
            self.alarms.pre_onset_false_alarm_steps += u64::from(false_alarm);
        }
    }
}

/// What the rules read at step `k`: the CSR lists, the true states, what arrived on each
/// link and the desired displacements.
struct RuleInputs<'a> {
    k: usize,
    offsets: &'a [usize],
    targets: &'a [usize],
    x: &'a [f64],
    received: &'a [f64],
    desired: &'a [f64],
    arrivals: &'a [sosh_mitigate::Arrival],
    truth: Truth<'a>,
}

/// The rules' inputs integrated into the next states: the dynamics, Δt, the velocities of
/// double integrators (zero at k = 0) and the inputs' scratch.
struct Control {
    dynamics: Dynamics,
    dt: f64,
    dim: usize,
    velocity: Vec<f64>,
    /// A step rule's inputs (all agents), and one agent's.
    u_step: Vec<f64>,
    u: Vec<f64>,
}

impl Control {
    fn new(exp: &Experiment, step_rule: bool) -> Self {
        let (n, dim) = (exp.graph.n_nodes(), exp.formation.dim());
        Self {
            dynamics: exp.dynamics,
            dt: exp.config.dt,
            dim,
            velocity: match exp.dynamics {
                Dynamics::Single => Vec::new(),
                Dynamics::Double { .. } => vec![0.0; n * dim],
            },
            u_step: vec![0.0; if step_rule { n * dim } else { 0 }],
            u: vec![0.0; dim],
        }
    }

    /// A step rule's inputs for every agent, integrated coordinate by coordinate as the
    /// per-agent loop does.
    fn step_rule(&mut self, rule: &mut StepRule, r: &RuleInputs<'_>, next: &mut [f64]) {
        self.u_step.iter_mut().for_each(|v| *v = 0.0);
        let view = sosh_mitigate::StepView {
            k: r.k,
            dim: self.dim,
            offsets: r.offsets,
            neighbors: r.targets,
            own: r.x,
            received: r.received,
            desired: r.desired,
            arrivals: r.arrivals,
        };
        rule.control(&view, &r.truth, &mut self.u_step);
        for (e, ((nx, xv), uv)) in next.iter_mut().zip(r.x).zip(&self.u_step).enumerate() {
            *nx = integrate(self.dynamics, self.dt, *xv, *uv, &mut self.velocity, e);
        }
    }

    /// Agent `i`'s rule: its view, its input, its next state.
    fn agent_rule(&mut self, i: usize, rule: &mut AgentRule, r: &RuleInputs<'_>, next: &mut [f64]) {
        let (dim, offsets) = (self.dim, r.offsets);
        let links = offsets[i] * dim..offsets[i + 1] * dim;
        let view = AgentView {
            agent: i,
            k: r.k,
            own: &r.x[i * dim..(i + 1) * dim],
            neighbors: &r.targets[offsets[i]..offsets[i + 1]],
            received: &r.received[links.clone()],
            desired: &r.desired[links],
            arrivals: r.arrivals.get(offsets[i]..offsets[i + 1]).unwrap_or(&[]),
        };
        self.u.iter_mut().for_each(|v| *v = 0.0);
        match rule {
            AgentRule::Local(rule) => rule.control(&view, &mut self.u),
            AgentRule::Oracle(rule) => rule.control(&view, &r.truth, &mut self.u),
        }
        for c in 0..dim {
            let e = i * dim + c;
            next[e] = integrate(
                self.dynamics,
                self.dt,
                r.x[e],
                self.u[c],
                &mut self.velocity,
                e,
            );
        }
    }
}

/// The next value of state coordinate `e` from its input `u`: `x − Δt u` for single
/// integrators; for double integrators `v ← v − Δt (u + k_v v)`, then `x + Δt v`.
#[inline]
fn integrate(dynamics: Dynamics, dt: f64, x: f64, u: f64, velocity: &mut [f64], e: usize) -> f64 {
    match dynamics {
        Dynamics::Single => x - dt * u,
        Dynamics::Double { k_v } => {
            let v = velocity[e] - dt * (u + k_v * velocity[e]);
            velocity[e] = v;
            x + dt * v
        }
    }
}

/// `received[l] = sent[targets[l]]` for rows of `D` values (a fixed-size copy per link, not
/// a call).
fn gather<const D: usize>(received: &mut [f64], sent: &[f64], targets: &[usize]) {
    let (rows, _) = received.as_chunks_mut::<D>();
    let (from, _) = sent.as_chunks::<D>();
    for (r, &j) in rows.iter_mut().zip(targets) {
        *r = from[j];
    }
}
