//! A trial's arrays as the kernels read them (deviation coordinates, CSR lists), the spoofed
//! links of a step, and what each step reads before its update.

use super::*;

/// The largest `|p|` of any coordinate. `|z| + p_max <= bound` implies `|z + p| <= bound`
/// for every agent, in floating point too, because rounding is monotone:
/// `|fl(z + p)| <= fl(|z| + |p|) <= fl(|z| + p_max)`.
pub(super) fn max_abs_position<const D: usize>(p: &[[f64; D]]) -> f64 {
    p.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Bytes a trial's [`Layout`] adds to the experiment's for `n` agents (its neighbour
/// indices and positions are the graph's and the formation's): the CSR offsets as `u32`.
pub(crate) fn layout_bytes(n: f64, _links: f64) -> f64 {
    4.0 * (n + 1.0)
}

/// What a trial's loop needs of the graph and the formation, in the kernels' layout: the
/// graph's own 4-byte neighbour lists and the formation's positions, read in place.
pub(super) struct Layout<'a, const D: usize> {
    pub(super) offsets: Vec<u32>,
    pub(super) targets: &'a [u32],
    pub(super) p: &'a [[f64; D]],
    /// [`max_abs_position`] of `p`.
    pub(super) p_max: f64,
    /// Initial states in deviation coordinates.
    pub(super) z0: Vec<[f64; D]>,
}

impl<'a, const D: usize> Layout<'a, D> {
    /// `None` when the graph has too many nodes or links for `u32` indices.
    pub(super) fn new(exp: &'a Experiment, setup: &TrialSetup) -> Option<Self> {
        let (offsets, targets) = exp.graph.csr_u32()?;
        // Offsets as u32 halve the bytes the hot loop streams per agent.
        let offsets = offsets
            .iter()
            .map(|&o| u32::try_from(o))
            .collect::<Result<Vec<u32>, _>>()
            .ok()?;
        let (p, _) = exp.formation.positions().as_chunks::<D>();
        let mut z0: Vec<[f64; D]> = to_arrays(&setup.x0);
        for (zi, pi) in z0.iter_mut().zip(p) {
            for c in 0..D {
                zi[c] -= pi[c];
            }
        }
        Some(Self {
            offsets,
            targets,
            p_max: max_abs_position(p),
            p,
            z0,
        })
    }

    pub(super) fn n(&self) -> usize {
        self.p.len()
    }

    pub(super) fn chunks(&self) -> usize {
        self.n().div_ceil(CHUNK).max(1)
    }
}

/// The links out of attacked agents and what their receivers get on them at this step.
pub(super) struct Spoofing<const D: usize> {
    /// Links from attacked agents, grouped by receiver.
    pub(super) links: Vec<AttackedLink>,
    /// Per agent its range in `links` (and in `special`).
    pub(super) first_special: Vec<u32>,
    /// This step's received value on every link of `links`, when patched.
    pub(super) special: Vec<(usize, [f64; D])>,
    /// This step's received value per attacked agent and receiver parity.
    pub(super) per_sender: Vec<[[f64; D]; 2]>,
    /// 2 when the spoofed value depends on the receiver's parity (`two_faced`), else 1.
    pub(super) parities: usize,
    pub(super) bias: Option<[f64; D]>,
    pub(super) abs_buf: Vec<[f64; D]>,
}

impl<const D: usize> Spoofing<D> {
    /// For a graph with a [`Layout`] (its 4-byte lists exist).
    pub(super) fn new(exp: &Experiment, attack: &crate::Attack) -> Self {
        let (offsets, targets) = exp.graph.csr_u32().expect("a graph with a kernel layout");
        let n = exp.graph.n_nodes();
        let mut links: Vec<AttackedLink> = Vec::new();
        for i in 0..n {
            for l in offsets[i]..offsets[i + 1] {
                if let Ok(r) = attack.agents().binary_search(&(targets[l] as usize)) {
                    links.push(AttackedLink {
                        i,
                        slot: l - offsets[i],
                        r,
                    });
                }
            }
        }
        // u32: fewer links than a kernel's u32 CSR holds.
        let mut first_special = vec![0u32; n + 1];
        for l in &links {
            first_special[l.i + 1] += 1;
        }
        for i in 0..n {
            first_special[i + 1] += first_special[i];
        }
        Self {
            special: vec![(0, [0.0; D]); links.len()],
            links,
            first_special,
            per_sender: vec![[[0.0; D]; 2]; attack.agents().len()],
            parities: if attack.depends_on_receiver() { 2 } else { 1 },
            bias: match attack.kind() {
                Some(crate::attack::AttackKind::Bias { vector }) if vector.len() == D => {
                    Some(std::array::from_fn(|c| vector[c]))
                }
                _ => None,
            },
            abs_buf: vec![[0.0; D]; attack.agents().len()],
        }
    }

    /// Whether the spoofed value can be written over the attacked agent's entry of a
    /// broadcast array that every agent reads directly (every receiver gets the same value).
    pub(super) fn in_place(&self) -> bool {
        self.parities == 1
    }

    /// What each receiver gets at step `k` on a link from an attacked agent: the spoofed
    /// broadcast, or for the oracle the hallucination of the sender's true state while it is
    /// attacked. Computed once per attacked agent (and receiver parity for `two_faced`) into
    /// `per_sender`; returns whether any attack is active.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn received<H: StateView<D> + ?Sized, Z: StateView<D> + ?Sized>(
        &mut self,
        k: usize,
        attack: &crate::Attack,
        oracle: Option<(f64, f64)>,
        memory: &AttackMemory,
        noise: &crate::noise::TrialNoise,
        honest: &H,
        z: &Z,
        p: &[[f64; D]],
    ) -> bool {
        let mut any_active = false;
        let mut honest_abs = [0.0; D];
        let mut out_abs = [0.0; D];
        for (r, &j) in attack.agents().iter().enumerate() {
            let active = attack.is_active(j, k);
            any_active |= active;
            let hj = honest.at(j);
            for parity in 0..self.parities {
                self.per_sender[r][parity] = match (oracle, active) {
                    (Some((gamma, m)), true) => {
                        hallucinate_oracle_deviation(gamma, m, &z.at(j), &p[j])
                    }
                    (_, false) => hj,
                    // The paper's attack, without the general path's slices: the same
                    // operations in the same order as `Attack::received_in`.
                    (None, true) if self.bias.is_some() => {
                        let b = self.bias.as_ref().expect("bias");
                        std::array::from_fn(|c| (hj[c] + p[j][c] + b[c]) - p[j][c])
                    }
                    (None, true) => {
                        for c in 0..D {
                            honest_abs[c] = hj[c] + p[j][c];
                        }
                        attack.received_in(
                            j,
                            parity,
                            k,
                            &honest_abs,
                            memory,
                            noise.injected(j),
                            &mut out_abs,
                        );
                        std::array::from_fn(|c| out_abs[c] - p[j][c])
                    }
                };
            }
        }
        any_active
    }

    /// Writes `per_sender` onto the links out of attacked agents.
    #[inline]
    pub(super) fn patch_links(&mut self) {
        for (e, l) in self.special.iter_mut().zip(&self.links) {
            e.0 = l.slot;
            e.1 = self.per_sender[l.r][if self.parities == 2 { l.i % 2 } else { 0 }];
        }
    }
}

/// Where a step's update reads what agents receive.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Reads {
    /// From the broadcast array `y` (noisy broadcasts, or spoofed values written in place),
    /// else straight from the states.
    pub(super) from_y: bool,
    /// Links out of attacked agents patched in `Spoofing::special`.
    pub(super) patched: bool,
}

/// The serial part of step `k` before the update: its noise, the honest broadcasts
/// `ζ_j = z_j + v_j` into `y`, the attack memory, and the values on links from attacked
/// agents. `copy_states`: on a small noise-free graph the states are copied into `y` so
/// that spoofed values can be written in place.
#[allow(clippy::too_many_arguments)]
// Inlined into each loop: on a small graph its calls were a tenth of a step.
#[inline(always)]
pub(super) fn before_update<const D: usize, Z: StateView<D> + ?Sized>(
    k: usize,
    attack: &crate::Attack,
    oracle: Option<(f64, f64)>,
    copy_states: bool,
    noise: &mut crate::noise::TrialNoise,
    memory: &mut AttackMemory,
    spoof: &mut Spoofing<D>,
    z: &Z,
    y: &mut Vec<[f64; D]>,
    p: &[[f64; D]],
) -> Reads {
    noise.draw_step();
    let noisy_broadcast = noise.broadcast().is_some();
    if let Some(v) = noise.broadcast() {
        for (j, yj) in y.iter_mut().enumerate() {
            let zj = z.at(j);
            for c in 0..D {
                yj[c] = zj[c] + v[j * D + c];
            }
        }
    }
    let any_active = if noisy_broadcast {
        record_memory(memory, k, attack.agents(), &y[..], p, &mut spoof.abs_buf);
        spoof.received(k, attack, oracle, memory, noise, &y[..], z, p)
    } else {
        record_memory(memory, k, attack.agents(), z, p, &mut spoof.abs_buf);
        spoof.received(k, attack, oracle, memory, noise, z, z, p)
    };
    let in_place = spoof.in_place() && (noisy_broadcast || copy_states);
    let copied = any_active && in_place && !noisy_broadcast;
    if copied {
        z.copy_into(y);
    }
    if any_active && in_place {
        for (r, &j) in attack.agents().iter().enumerate() {
            y[j] = spoof.per_sender[r][0];
        }
    } else if any_active {
        spoof.patch_links();
    }
    Reads {
        from_y: noisy_broadcast || copied,
        patched: any_active && !in_place,
    }
}
