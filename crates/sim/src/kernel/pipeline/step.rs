//! One step of the pipeline kernel: per agent its links' residuals against their thresholds,
//! the flags they raise, the hallucinations that replace flagged neighbours, and the update.

use super::*;

/// Bit 31 of a `list_at` entry: the link's entries are the complement, taken off the total.
pub(super) const SUBTRACT: u32 = 1 << 31;

/// Largest degree whose held values the fast path gathers on the stack, in a buffer of
/// 16 or 32 values (with the agent's own state; a power of two, so that a masked index needs
/// no bounds check).
pub(super) const GATHER: usize = 31;

/// The largest `t` with `√t ≤ δ` (correctly rounded square root), so that `r = √(sq) > δ`
/// exactly when `sq > t` and the fast path tests a link without the square root. The square
/// root is monotone, so the exceedance set is `sq > t`; `δ²` is within an ulp of `t` and
/// the two walks only fix that ulp.
pub(super) fn square_threshold(delta: f64) -> f64 {
    if delta.is_nan() {
        return f64::NAN;
    }
    if delta < 0.0 {
        return -1.0;
    }
    if delta == f64::INFINITY {
        return f64::INFINITY;
    }
    let mut t = delta * delta;
    if t == f64::INFINITY {
        // Every finite square has a root below δ; only an infinite one exceeds it.
        return f64::MAX;
    }
    while t > 0.0 && t.sqrt() > delta {
        t = t.next_down();
    }
    while t.next_up() < f64::INFINITY && t.next_up().sqrt() <= delta {
        t = t.next_up();
    }
    t
}

/// Read-only inputs of one step of the pipeline.
pub(super) struct Step<'a, const D: usize> {
    pub(super) k: usize,
    pub(super) warm: bool,
    pub(super) onset: usize,
    pub(super) dt: f64,
    pub(super) bound: f64,
    pub(super) rule: FlagRule,
    pub(super) reconnect: Option<usize>,
    pub(super) oracle: Option<(f64, f64)>,
    pub(super) any_attacked: bool,
    pub(super) offsets: &'a [usize],
    pub(super) tgt: &'a [u32],
    pub(super) list: &'a [u16],
    pub(super) list_at: &'a [u32],
    pub(super) delta: &'a [f64],
    pub(super) delta_sq: &'a [f64],
    pub(super) near_attacked: &'a [bool],
    pub(super) mean: &'a [f64],
    pub(super) std: &'a [f64],
    pub(super) agent_delta: &'a [f64],
    pub(super) honest: &'a [[f64; D]],
    pub(super) z: &'a [[f64; D]],
    pub(super) z_prev: &'a [[f64; D]],
    pub(super) p: &'a [[f64; D]],
    pub(super) honest_prev: &'a [[f64; D]],
    pub(super) spoofed_prev: &'a [[f64; D]],
    pub(super) spoof_at: &'a [u32],
    pub(super) spoofed: &'a [(usize, usize, [f64; D])],
    pub(super) attacked_now: &'a [bool],
    pub(super) det_at: &'a [u32],
    pub(super) process: Option<&'a [f64]>,
    /// Double integrators' `k_v` (`None`: single integrators).
    pub(super) k_v: Option<f64>,
}

/// The per-agent and per-link outputs of a run of consecutive agents from `first` on (link
/// arrays start at that agent's first link).
pub(super) struct Links<'a, const D: usize> {
    pub(super) first: usize,
    pub(super) next: &'a mut [[f64; D]],
    pub(super) halluc: &'a mut [[f64; D]],
    pub(super) flagged: &'a mut [bool],
    pub(super) agree: &'a mut [u32],
    pub(super) n_flagged: &'a mut [u32],
    /// Per-link sequential detectors (empty for the κσ test).
    pub(super) seq: &'a mut [AnyDetector],
    /// Double integrators: the agents' velocities (empty for single integrators).
    pub(super) velocity: &'a mut [[f64; D]],
}

impl<'a, const D: usize> Links<'a, D> {
    /// Splits off the agents before `at` (absolute index), whose links end at `link_at`
    /// (relative to this run's first link).
    pub(super) fn split(self, at: usize, link_at: usize) -> (Links<'a, D>, Links<'a, D>) {
        let (n0, n1) = self.next.split_at_mut(at - self.first);
        let (c0, c1) = self.n_flagged.split_at_mut(at - self.first);
        let lo = link_at;
        let (h0, h1) = self.halluc.split_at_mut(lo);
        let (f0, f1) = self.flagged.split_at_mut(lo);
        let (g0, g1) = self.agree.split_at_mut(lo);
        let (s0, s1) = self
            .seq
            .split_at_mut(if self.seq.is_empty() { 0 } else { lo });
        let (v0, v1) = self.velocity.split_at_mut(if self.velocity.is_empty() {
            0
        } else {
            at - self.first
        });
        (
            Links {
                first: self.first,
                next: n0,
                halluc: h0,
                flagged: f0,
                agree: g0,
                n_flagged: c0,
                seq: s0,
                velocity: v0,
            },
            Links {
                first: at,
                next: n1,
                halluc: h1,
                flagged: f1,
                agree: g1,
                n_flagged: c1,
                seq: s1,
                velocity: v1,
            },
        )
    }
}

/// One agent's per-link state: hallucinations, flags, agreeing-step counts and sequential
/// detectors (empty for the κσ test) of its links.
pub(super) struct AgentLinks<'a, const D: usize> {
    pub(super) halluc: &'a mut [[f64; D]],
    pub(super) flagged: &'a mut [bool],
    pub(super) agree: &'a mut [u32],
    pub(super) seq: &'a mut [AnyDetector],
}

/// What a chunk of agents reports from one step, and its scratch.
pub(super) struct Acc<const D: usize> {
    pub(super) alarms: AlarmCounts,
    pub(super) flags: Vec<FlagEvent>,
    pub(super) hits: Vec<u32>,
    pub(super) diverged: bool,
    pub(super) vals: Vec<[f64; D]>,
    pub(super) ys: Vec<[f64; D]>,
    pub(super) res: Vec<f64>,
    pub(super) status: Vec<LinkStatus>,
}

impl<const D: usize> Default for Acc<D> {
    fn default() -> Self {
        Self {
            alarms: AlarmCounts::default(),
            flags: Vec::new(),
            hits: Vec::new(),
            diverged: false,
            vals: Vec::new(),
            ys: Vec::new(),
            res: Vec::new(),
            status: Vec::new(),
        }
    }
}

impl<const D: usize> Step<'_, D> {
    /// Link `l`'s calibration statistics, for a sequential detector.
    #[inline(always)]
    pub(super) fn stats(&self, l: usize) -> Stats {
        Stats {
            count: 0,
            mean: self.mean[l],
            std: self.std[l],
        }
    }

    /// What link `l`'s receiver gets at this step.
    #[inline]
    pub(super) fn received(&self, l: usize) -> [f64; D] {
        match self.spoof_at[l] {
            u32::MAX => self.honest[self.tgt[l] as usize],
            s => self.spoofed[s as usize].2,
        }
    }

    /// What link `l`'s receiver got at the previous step.
    #[inline]
    pub(super) fn received_prev(&self, l: usize) -> [f64; D] {
        match self.spoof_at[l] {
            u32::MAX => self.honest_prev[self.tgt[l] as usize],
            s => self.spoofed_prev[s as usize],
        }
    }

    /// Nominal update of `j` (link `l`) from `from` and i's held values at k − 1 (`vals`,
    /// own state last, summing to `total`): `from − Δt Σ_seen (from − b)`.
    #[inline(always)]
    pub(super) fn nominal(
        &self,
        l: usize,
        from: &[f64; D],
        vals: &[[f64; D]],
        total: &[f64; D],
    ) -> [f64; D] {
        let (at, end) = (self.list_at[l], self.list_at[l + 1] & !SUBTRACT);
        let start = at & !SUBTRACT;
        let terms = &self.list[start as usize..end as usize];
        let mut sb = [0.0; D];
        for &e in terms {
            let b = vals[e as usize];
            for c in 0..D {
                sb[c] += b[c];
            }
        }
        let (cnt, sum_b) = if at & SUBTRACT != 0 {
            let all: [f64; D] = std::array::from_fn(|c| total[c] - sb[c]);
            (vals.len() as f64 - terms.len() as f64, all)
        } else {
            (terms.len() as f64, sb)
        };
        std::array::from_fn(|c| from[c] - self.dt * (cnt * from[c] - sum_b[c]))
    }

    /// [`Step::nominal`] over the fast path's stack buffer (the entries are below its
    /// length, so masking them changes nothing and spares the bounds checks).
    #[inline(always)]
    pub(super) fn nominal_held<const B: usize>(
        &self,
        l: usize,
        from: &[f64; D],
        buf: &[[f64; D]; B],
        closed: f64,
        total: &[f64; D],
    ) -> [f64; D] {
        let (at, end) = (self.list_at[l], self.list_at[l + 1] & !SUBTRACT);
        let start = at & !SUBTRACT;
        let terms = &self.list[start as usize..end as usize];
        let mut sb = [0.0; D];
        for &e in terms {
            let b = buf[e as usize & (B - 1)];
            for c in 0..D {
                sb[c] += b[c];
            }
        }
        let (cnt, sum_b) = if at & SUBTRACT != 0 {
            let all: [f64; D] = std::array::from_fn(|c| total[c] - sb[c]);
            (closed - terms.len() as f64, all)
        } else {
            (terms.len() as f64, sb)
        };
        std::array::from_fn(|c| from[c] - self.dt * (cnt * from[c] - sum_b[c]))
    }

    /// Runs every chunk of `CHUNK` agents, in parallel halves when `parallel`.
    pub(super) fn chunks(&self, links: Links<'_, D>, accs: &mut [Acc<D>], parallel: bool) {
        let n = self.offsets.len() - 1;
        if accs.len() == 1 {
            self.chunk(links, &mut accs[0], None, n);
            return;
        }
        let mid = accs.len() / 2;
        let at = links.first + mid * CHUNK;
        let link_at = self.offsets[at] - self.offsets[links.first];
        let (left, right) = links.split(at, link_at);
        let (a0, a1) = accs.split_at_mut(mid);
        if parallel {
            rayon::join(
                || self.chunks(left, a0, true),
                || self.chunks(right, a1, true),
            );
        } else {
            self.chunks(left, a0, false);
            self.chunks(right, a1, false);
        }
    }

    /// One step of agents `links.first..` up to `links.next.len()` of them (at most `last`).
    pub(super) fn chunk(
        &self,
        links: Links<'_, D>,
        acc: &mut Acc<D>,
        mut observer: Option<Observer<'_>>,
        last: usize,
    ) {
        let Links {
            first,
            next,
            halluc,
            flagged,
            agree,
            n_flagged,
            seq,
            velocity,
        } = links;
        let base = self.offsets[first];
        let count = next.len().min(last - first);
        // The fast path covers agents with no spoofed neighbour under the per-link rule,
        // unobserved: it does what the general path does for them, in the same order, with
        // its values on the stack and the tests `√sq > δ`, `√sq ≤ δ` as `sq > t`, `sq ≤ t`.
        let fast = observer.is_none() && self.rule == FlagRule::Link;
        for r in 0..count {
            let i = first + r;
            let range = self.offsets[i] - base..self.offsets[i + 1] - base;
            let deg = range.len();
            let sq: &mut [AnyDetector] = if seq.is_empty() {
                &mut []
            } else {
                &mut seq[range.clone()]
            };
            let (u, nf) = if fast && !self.near_attacked[i] && deg <= GATHER {
                let (h, f, a) = (
                    &mut halluc[range.clone()],
                    &mut flagged[range.clone()],
                    &mut agree[range],
                );
                let own = AgentLinks {
                    halluc: h,
                    flagged: f,
                    agree: a,
                    seq: sq,
                };
                if deg < 16 {
                    self.unspoofed::<16>(i, own, n_flagged[r], acc)
                } else {
                    self.unspoofed::<32>(i, own, n_flagged[r], acc)
                }
            } else {
                let own = AgentLinks {
                    halluc: &mut halluc[range.clone()],
                    flagged: &mut flagged[range.clone()],
                    agree: &mut agree[range],
                    seq: sq,
                };
                self.general(i, own, acc, observer.as_mut())
            };
            n_flagged[r] = nf;
            self.finish(i, u, &mut next[r], velocity.get_mut(r), acc);
        }
    }

    /// The fast path of agent `i` (degree below `B`, no spoofed neighbour, per-link rule, no
    /// observer), with `was_flagged` of its links flagged before the step: its
    /// control input and how many links are flagged after. Kept whole: split into helpers
    /// (the held values, the reconnect vote, the agent's counts) it ran about 5% slower.
    #[inline(always)]
    pub(super) fn unspoofed<const B: usize>(
        &self,
        i: usize,
        own: AgentLinks<'_, D>,
        was_flagged: u32,
        acc: &mut Acc<D>,
    ) -> ([f64; D], u32) {
        let AgentLinks {
            halluc,
            flagged,
            agree,
            seq,
        } = own;
        let (k, warm) = (self.k, self.warm);
        let range = self.offsets[i]..self.offsets[i + 1];
        let deg = range.len();
        let tg = &self.tgt[range.clone()];
        let zi = self.z[i];
        let mut u = [0.0; D];
        if !warm && was_flagged == 0 {
            // Before the warm-up nothing is tested and, with no flags, all is received.
            for &j in tg {
                let y = self.honest[j as usize];
                for c in 0..D {
                    u[c] += zi[c] - y[c];
                }
            }
            return (u, 0);
        }
        let flagged = &mut flagged[..deg];
        let halluc = &mut halluc[..deg];
        let agree = &mut agree[..deg];
        // i's values at k − 1 (held per slot, then its own state) and their sum.
        let mut buf = [[0.0; D]; B];
        if was_flagged == 0 {
            for (b, &j) in buf.iter_mut().zip(tg) {
                *b = self.honest_prev[j as usize];
            }
        } else {
            for (q, (b, &j)) in buf.iter_mut().zip(tg).enumerate() {
                *b = if flagged[q] {
                    halluc[q]
                } else {
                    self.honest_prev[j as usize]
                };
            }
        }
        buf[deg] = self.z_prev[i];
        let closed = (deg + 1) as f64;
        let mut total = [0.0; D];
        for v in &buf[..=deg] {
            for c in 0..D {
                total[c] += v[c];
            }
        }
        let limits = &self.delta_sq[range.clone()];
        let (mut tests, mut alarms, mut n_flagged) = (0u64, 0u64, 0u32);
        for (q, (&j, &limit)) in tg.iter().zip(limits).enumerate() {
            let l = range.start + q;
            let y = self.honest[j as usize];
            let was = flagged[q];
            // A flagged link's residual matters only to reconnect it.
            if warm && (!was || self.reconnect.is_some()) {
                // A trusted link held what it received.
                let prev = if was {
                    self.honest_prev[j as usize]
                } else {
                    buf[q]
                };
                let pred = self.nominal_held(l, &prev, &buf, closed, &total);
                let mut sq = 0.0;
                for c in 0..D {
                    let e = y[c] - pred[c];
                    sq += e * e;
                }
                if !was {
                    tests += 1;
                    let alarm = if seq.is_empty() {
                        sq > limit
                    } else {
                        seq[q].step(sq.sqrt(), &self.stats(l))
                    };
                    if alarm {
                        alarms += 1;
                        flagged[q] = true;
                        agree[q] = 0;
                        acc.flags.push(FlagEvent {
                            step: k,
                            agent: i,
                            neighbor: j as usize,
                            attacked: false,
                        });
                    }
                } else if let Some(m) = self.reconnect {
                    let agrees = if seq.is_empty() {
                        sq <= limit
                    } else {
                        !seq[q].step(sq.sqrt(), &self.stats(l))
                    };
                    if agrees {
                        agree[q] += 1;
                        if agree[q] as usize >= m {
                            flagged[q] = false;
                            if let Some(d) = seq.get_mut(q) {
                                d.reset();
                            }
                        }
                    } else {
                        agree[q] = 0;
                    }
                }
            }
            let b = if !flagged[q] {
                y
            } else {
                let h = match self.oracle {
                    None => self.nominal_held(l, &buf[q], &buf, closed, &total),
                    Some((gamma, m)) => hallucinate_oracle_deviation(
                        gamma,
                        m,
                        &self.z[j as usize],
                        &self.p[j as usize],
                    ),
                };
                halluc[q] = h;
                h
            };
            for c in 0..D {
                u[c] += zi[c] - b[c];
            }
            n_flagged += u32::from(flagged[q]);
        }
        acc.alarms.link_tests += tests;
        acc.alarms.false_alarms += alarms;
        if deg > 0 {
            let (any_tested, any_false) = (u64::from(tests > 0), u64::from(alarms > 0));
            acc.alarms.agent_steps += any_tested;
            acc.alarms.agent_false_alarm_steps += any_false;
            if self.any_attacked && k < self.onset {
                acc.alarms.pre_onset_agent_steps += any_tested;
                acc.alarms.pre_onset_false_alarm_steps += any_false;
            }
        }
        (u, n_flagged)
    }

    /// An agent's step in the alarm counts: whether any of its links was tested, and whether
    /// any raised a false alarm.
    #[inline(always)]
    pub(super) fn count_agent_step(&self, acc: &mut Acc<D>, any_tested: bool, any_false: bool) {
        let (any_tested, any_false) = (u64::from(any_tested), u64::from(any_false));
        acc.alarms.agent_steps += any_tested;
        acc.alarms.agent_false_alarm_steps += any_false;
        if self.any_attacked && self.k < self.onset {
            acc.alarms.pre_onset_agent_steps += any_tested;
            acc.alarms.pre_onset_false_alarm_steps += any_false;
        }
    }

    /// Agent `i`'s update from its control input `u`.
    #[inline(always)]
    pub(super) fn finish(
        &self,
        i: usize,
        u: [f64; D],
        out: &mut [f64; D],
        velocity: Option<&mut [f64; D]>,
        acc: &mut Acc<D>,
    ) {
        // Double integrators: the rules' semi-implicit Euler step, v ← v − Δt (u + k_v v).
        let step: [f64; D] = match (self.k_v, velocity) {
            (Some(k_v), Some(vel)) => {
                for c in 0..D {
                    vel[c] -= self.dt * (u[c] + k_v * vel[c]);
                }
                *vel
            }
            _ => u,
        };
        let double = self.k_v.is_some();
        for c in 0..D {
            let mut v = if double {
                self.z[i][c] + self.dt * step[c]
            } else {
                self.z[i][c] - self.dt * step[c]
            };
            if let Some(w) = self.process {
                v += w[i * D + c];
            }
            out[c] = v;
            acc.diverged |=
                !(v + self.p[i][c]).is_finite() || (v + self.p[i][c]).abs() > self.bound;
        }
    }
}

/// A flagged link's vote to reconnect: `m` agreeing steps in a row clear its flag (and
/// reset its sequential detector); a disagreeing one restarts the count.
#[inline(always)]
pub(super) fn vote_reconnect(
    agrees: bool,
    m: usize,
    q: usize,
    flagged: &mut [bool],
    agree: &mut [u32],
    seq: &mut [AnyDetector],
) {
    if agrees {
        agree[q] += 1;
        if agree[q] as usize >= m {
            flagged[q] = false;
            if let Some(d) = seq.get_mut(q) {
                d.reset();
            }
        }
    } else {
        agree[q] = 0;
    }
}
