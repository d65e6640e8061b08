//! The pipeline kernel's general path for one agent: every stage (residuals, alarms under
//! either flag rule, reconnection, hallucinations, control) with observers and spoofed
//! neighbours, where the fast path in `step.rs` does not apply.

use super::step::vote_reconnect;
use super::*;

/// What one step did to a link: tested, alarmed, flagged before and after.
#[derive(Debug, Clone, Copy)]
struct Verdict {
    tested: bool,
    alarm: bool,
    was: bool,
    flagged: bool,
}

impl<const D: usize> Step<'_, D> {
    /// Link `l` of agent `i` in the counts: a test of a link from a normal agent and its
    /// false alarm, a new flag, and a detection of an attacked sender after the onset.
    #[inline(always)]
    fn account_link(
        &self,
        alarms: &mut AlarmCounts,
        flags: &mut Vec<FlagEvent>,
        hits: &mut Vec<u32>,
        i: usize,
        l: usize,
        v: Verdict,
    ) {
        let Verdict {
            tested,
            alarm,
            was,
            flagged,
        } = v;
        let j = self.tgt[l] as usize;
        if tested && !self.attacked_now[j] {
            alarms.link_tests += 1;
            alarms.false_alarms += u64::from(alarm);
        }
        if flagged && !was {
            flags.push(FlagEvent {
                step: self.k,
                agent: i,
                neighbor: j,
                attacked: self.attacked_now[j],
            });
        }
        if flagged && self.k >= self.onset && self.det_at[l] != u32::MAX {
            hits.push(self.det_at[l]);
        }
    }

    /// 1–2 for agent `i`: each link's received value into `ys` and its residual against the
    /// nominal prediction into `res` (NaN before the warm-up); the sum of the trusted links'.
    fn residuals(
        &self,
        i: usize,
        flagged: &[bool],
        vals: &[[f64; D]],
        total: &[f64; D],
        ys: &mut Vec<[f64; D]>,
        res: &mut Vec<f64>,
    ) -> f64 {
        let warm = self.warm;
        let mut tested_sum = 0.0;
        ys.clear();
        for (q, l) in (self.offsets[i]..self.offsets[i + 1]).enumerate() {
            let y = self.received(l);
            ys.push(y);
            res.push(if warm {
                // A trusted link held what it received.
                let prev = if flagged[q] {
                    self.received_prev(l)
                } else {
                    vals[q]
                };
                let pred = self.nominal(l, &prev, vals, total);
                let mut sq = 0.0;
                for c in 0..D {
                    let e = y[c] - pred[c];
                    sq += e * e;
                }
                sq.sqrt()
            } else {
                f64::NAN
            });
            if !flagged[q] && warm {
                tested_sum += res[q];
            }
        }
        tested_sum
    }

    /// Agent `i`'s values at k − 1 into `vals`: per slot the held hallucination of a
    /// flagged link or what the link received, then its own state.
    fn held_values(
        &self,
        i: usize,
        flagged: &[bool],
        halluc: &[[f64; D]],
        vals: &mut Vec<[f64; D]>,
    ) {
        vals.clear();
        for (q, l) in (self.offsets[i]..self.offsets[i + 1]).enumerate() {
            vals.push(if flagged[q] {
                halluc[q]
            } else {
                self.received_prev(l)
            });
        }
        vals.push(self.z_prev[i]);
    }

    /// The agent rule's pick: among the trusted links `range` (residuals `res`), the one
    /// whose residual lies the most standard deviations above its mean (ties keep the lower
    /// slot, as the rules do).
    fn most_deviant(
        &self,
        range: std::ops::Range<usize>,
        flagged: &[bool],
        res: &[f64],
    ) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (q, l) in range.enumerate() {
            if flagged[q] {
                continue;
            }
            let e = res[q] - self.mean[l];
            let zs = if self.std[l] > 0.0 {
                e / self.std[l]
            } else {
                e * 1e12
            };
            if best.is_none_or(|(_, b)| zs.total_cmp(&b).is_gt()) {
                best = Some((l, zs));
            }
        }
        best.map(|b| b.0)
    }

    /// Agent `i` through every stage with its links' state (`halluc`, `flagged`, `agree`
    /// of its own links): its control input and how many of its links are flagged after.
    pub(super) fn general(
        &self,
        i: usize,
        own: AgentLinks<'_, D>,
        acc: &mut Acc<D>,
        observer: Option<&mut Observer<'_>>,
    ) -> ([f64; D], u32) {
        let AgentLinks {
            halluc,
            flagged,
            agree,
            seq,
        } = own;
        let (k, warm) = (self.k, self.warm);
        let range = self.offsets[i]..self.offsets[i + 1];
        let zi = self.z[i];
        // i's values at k − 1: held values per slot, then its own state; and their sum.
        self.held_values(i, flagged, halluc, &mut acc.vals);
        acc.res.clear();
        let vals = &acc.vals;
        let mut total = [0.0; D];
        for v in vals {
            for c in 0..D {
                total[c] += v[c];
            }
        }
        // 1–2. Predict and form residuals of every link.
        let tested_sum = self.residuals(i, flagged, vals, &total, &mut acc.ys, &mut acc.res);
        // Alarms on the trusted, warmed-up links (eq. residual_detect).
        let agent_pick = if self.rule == FlagRule::Agent && warm && tested_sum > self.agent_delta[i]
        {
            self.most_deviant(range.clone(), flagged, &acc.res)
        } else {
            None
        };
        // 3. Disconnect or reconnect; 4. control on the held values; accounting.
        let mut u = [0.0; D];
        let (mut any_tested, mut any_false) = (false, false);
        let mut n_flagged = 0;
        acc.status.clear();
        for (q, l) in range.clone().enumerate() {
            let j = self.tgt[l] as usize;
            let r = acc.res[q];
            let tested = warm && !flagged[q];
            let alarm = match self.rule {
                FlagRule::Link if !seq.is_empty() => tested && seq[q].step(r, &self.stats(l)),
                FlagRule::Link => tested && r > self.delta[l],
                FlagRule::Agent => agent_pick == Some(l),
            };
            let was = flagged[q];
            if !was {
                if alarm {
                    flagged[q] = true;
                    agree[q] = 0;
                }
            } else if let (Some(m), true) = (self.reconnect, warm) {
                let agrees = if seq.is_empty() {
                    r <= self.delta[l]
                } else {
                    !seq[q].step(r, &self.stats(l))
                };
                vote_reconnect(agrees, m, q, flagged, agree, seq);
            }
            if observer.is_some() {
                acc.status.push(LinkStatus {
                    neighbor: j,
                    residual: warm.then_some(r),
                    tested,
                    alarm,
                    flagged: flagged[q],
                });
            }
            let b = if !flagged[q] {
                acc.ys[q]
            } else {
                let h = match self.oracle {
                    None => self.nominal(l, &vals[q], vals, &total),
                    Some((gamma, m)) => {
                        hallucinate_oracle_deviation(gamma, m, &self.z[j], &self.p[j])
                    }
                };
                halluc[q] = h;
                h
            };
            for c in 0..D {
                u[c] += zi[c] - b[c];
            }
            if tested && !self.attacked_now[j] {
                any_tested = true;
                any_false |= alarm;
            }
            let verdict = Verdict {
                tested,
                alarm,
                was,
                flagged: flagged[q],
            };
            self.account_link(
                &mut acc.alarms,
                &mut acc.flags,
                &mut acc.hits,
                i,
                l,
                verdict,
            );
            n_flagged += u32::from(flagged[q]);
        }
        if let Some(obs) = observer {
            obs(k, i, &acc.status);
        }
        if !range.is_empty() {
            self.count_agent_step(acc, any_tested, any_false);
        }
        (u, n_flagged)
    }
}
