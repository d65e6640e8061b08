//! `[network]`: what the links deliver — i.i.d. packet loss per link and step — and what a
//! receiver uses when nothing arrives (the missing-message rule, shared with denial-of-service
//! attacks).

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sosh_mitigate::Arrival;

use crate::spec::{ConfigError, MissingSpec, NetworkSpec};

/// Longest message delay, in steps.
pub const MAX_DELAY: usize = 1000;

/// The checked network model of an experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Network {
    /// Loss probability per directed link and step, in `[0, 1]`.
    pub loss: f64,
    /// Message delays `delay..=delay_max`, in steps (`(0, 0)`: at once).
    pub delay: (usize, usize),
    /// One draw per undirected link.
    pub symmetric: bool,
    /// The missing-message rule: hold the last value (`true`) or leave the link out.
    pub hold: bool,
    /// Links only between agents within a radius (`[network.proximity]`).
    pub proximity: Option<sosh_graph::Proximity>,
}

impl Network {
    /// The static network of the paper: every message arrives.
    pub const RELIABLE: Network = Network {
        loss: 0.0,
        delay: (0, 0),
        symmetric: false,
        hold: true,
        proximity: None,
    };

    /// Checks `network.loss`.
    pub fn from_spec(spec: &NetworkSpec, dim: usize) -> Result<Network, ConfigError> {
        if !(0.0..=1.0).contains(&spec.loss) {
            return Err(ConfigError::new(
                "network.loss",
                format!("must be a probability in [0, 1], got {}", spec.loss),
            ));
        }
        let hi = spec.delay_max.unwrap_or(spec.delay);
        if spec.delay > MAX_DELAY || hi > MAX_DELAY {
            return Err(ConfigError::new(
                if spec.delay > MAX_DELAY {
                    "network.delay"
                } else {
                    "network.delay_max"
                },
                format!(
                    "must be at most {MAX_DELAY} steps, got {}",
                    spec.delay.max(hi)
                ),
            ));
        }
        if hi < spec.delay {
            return Err(ConfigError::new(
                "network.delay_max",
                format!("must be >= network.delay = {}, got {hi}", spec.delay),
            ));
        }
        Ok(Network {
            loss: spec.loss,
            delay: (spec.delay, hi),
            symmetric: spec.loss_symmetric,
            hold: spec.missing == MissingSpec::Hold,
            proximity: spec.proximity.as_ref().map(|p| p.check(dim)).transpose()?,
        })
    }

    /// Whether messages can be lost.
    pub fn lossy(&self) -> bool {
        self.loss > 0.0
    }

    /// Whether messages can be delayed.
    pub fn delayed(&self) -> bool {
        self.delay.1 > 0
    }
}

/// The stream of a trial's random message delays (`2⁶⁰ + trial` of the seed).
pub fn delay_rng(seed: u64, trial: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((1u64 << 60) + trial as u64);
    rng
}

/// What the links of one trial deliver when some can be silent or late: per link whether
/// nothing (new) arrived at a step, and the last value that did.
pub(crate) struct Delivery {
    net: Network,
    dim: usize,
    missing: Vec<bool>,
    arrivals: Vec<Arrival>,
    last: Vec<f64>,
    losses: Option<Losses>,
    delays: Option<DelayLine>,
}

impl Delivery {
    /// The delivery of trial `trial` (of the experiment's `seed`) on `graph` for agents of
    /// `dim` coordinates; `None` when every message arrives at once (no loss, delay or
    /// denial of service).
    pub(crate) fn new(
        net: Network,
        graph: &sosh_graph::Graph,
        (dim, seed): (usize, u64),
        attack: &crate::Attack,
        trial: usize,
    ) -> Option<Self> {
        if !(net.lossy() || net.delayed() || attack.is_dos()) {
            return None;
        }
        let (offsets, targets) = graph.csr();
        let links = targets.len();
        Some(Delivery {
            net,
            dim,
            missing: vec![false; links],
            arrivals: vec![Arrival::Fresh; links],
            last: Vec::new(),
            losses: Losses::new(&net, offsets, targets, seed, trial),
            delays: DelayLine::new(&net, links, dim, seed, trial),
        })
    }

    /// Step `k`: `received` holds what was sent on every link. Marks what is lost (every link
    /// delivers step 0) or silenced by the attack, lets the delays deliver, and writes the
    /// last value that arrived where nothing did; returns what arrived on every link.
    pub(crate) fn deliver(
        &mut self,
        k: usize,
        attack: &crate::Attack,
        offsets: &[usize],
        targets: &[usize],
        received: &mut [f64],
    ) -> &[Arrival] {
        self.mark(k, attack, offsets, targets);
        if let Some(line) = self.delays.as_mut() {
            line.deliver(k, received, &mut self.missing);
        }
        let d = self.dim;
        if k == 0 {
            self.last = received.to_vec();
        } else {
            for (l, &m) in self.missing.iter().enumerate() {
                let row = l * d..(l + 1) * d;
                if m {
                    received[row.clone()].copy_from_slice(&self.last[row]);
                } else {
                    self.last[row.clone()].copy_from_slice(&received[row]);
                }
            }
        }
        self.arrivals_from_missing()
    }

    /// Whether messages arrive at once or not at all (no delays): then
    /// [`Self::arrivals`] alone says what [`Self::deliver`] would deliver, and a caller that
    /// keeps every link's last value writes only the links whose message arrived.
    pub(crate) fn undelayed(&self) -> bool {
        self.delays.is_none()
    }

    /// Step `k` without delays ([`Self::undelayed`]): what arrives on every link, from the
    /// same draws as [`Self::deliver`], without touching any value.
    pub(crate) fn arrivals(
        &mut self,
        k: usize,
        attack: &crate::Attack,
        offsets: &[usize],
        targets: &[usize],
    ) -> &[Arrival] {
        debug_assert!(self.undelayed());
        self.mark(k, attack, offsets, targets);
        self.arrivals_from_missing()
    }

    /// Marks in `missing` the links lost or silenced at step `k` (none at step 0).
    fn mark(&mut self, k: usize, attack: &crate::Attack, offsets: &[usize], targets: &[usize]) {
        self.missing.iter_mut().for_each(|m| *m = false);
        if k > 0 {
            if let Some(losses) = self.losses.as_mut() {
                for &l in losses.draw() {
                    self.missing[l] = true;
                }
            }
            if attack.is_dos() {
                for i in 0..offsets.len() - 1 {
                    for l in offsets[i]..offsets[i + 1] {
                        self.missing[l] |= attack.drops(targets[l], i, k);
                    }
                }
            }
        }
    }

    fn arrivals_from_missing(&mut self) -> &[Arrival] {
        let gone = if self.net.hold {
            Arrival::Held
        } else {
            Arrival::Absent
        };
        for (a, &m) in self.arrivals.iter_mut().zip(&self.missing) {
            *a = if m { gone } else { Arrival::Fresh };
        }
        &self.arrivals
    }
}

/// The messages in flight on every link: what was sent in the last `delay_max + 1` steps and
/// when each arrives.
pub(crate) struct DelayLine {
    lo: usize,
    hi: usize,
    links: usize,
    dim: usize,
    /// Per slot `s mod (hi + 1)`: the values sent at step `s` (`links × dim`) and their
    /// arrival steps (`usize::MAX`: lost).
    sent: Vec<f64>,
    arrive: Vec<usize>,
    /// Per link: the send step of the newest message delivered.
    newest: Vec<usize>,
    rng: Option<ChaCha8Rng>,
}

impl DelayLine {
    /// `None` when messages arrive at once.
    pub(crate) fn new(
        net: &Network,
        links: usize,
        dim: usize,
        seed: u64,
        trial: usize,
    ) -> Option<Self> {
        let (lo, hi) = net.delay;
        (hi > 0).then(|| DelayLine {
            lo,
            hi,
            links,
            dim,
            sent: vec![0.0; (hi + 1) * links * dim],
            arrive: vec![0; (hi + 1) * links],
            newest: vec![0; links],
            rng: (hi > lo).then(|| delay_rng(seed, trial)),
        })
    }

    /// Step `k`: `received` holds what was sent on every link and `missing[l]` whether it is
    /// lost. Rewrites `received` with the newest message that has arrived by `k` on each link
    /// and sets `missing[l]` where nothing newer than the last delivered one arrived. The
    /// messages of step 0 arrive at once.
    pub(crate) fn deliver(&mut self, k: usize, received: &mut [f64], missing: &mut [bool]) {
        let (slots, d, w) = (self.hi + 1, self.dim, self.links * self.dim);
        let slot = k % slots;
        self.sent[slot * w..(slot + 1) * w].copy_from_slice(received);
        for l in 0..self.links {
            let delay = match self.rng.as_mut() {
                Some(rng) => rng.random_range(self.lo..=self.hi),
                None => self.lo,
            };
            self.arrive[slot * self.links + l] = if k == 0 {
                0
            } else if missing[l] {
                usize::MAX
            } else {
                k + delay
            };
        }
        for l in 0..self.links {
            let first = k.saturating_sub(self.hi);
            let from = (first..=k)
                .rev()
                .take_while(|&s| k == 0 || s > self.newest[l])
                .find(|&s| self.arrive[(s % slots) * self.links + l] <= k);
            match from {
                Some(s) => {
                    self.newest[l] = s;
                    let at = (s % slots) * w + l * d;
                    received[l * d..(l + 1) * d].copy_from_slice(&self.sent[at..at + d]);
                    missing[l] = false;
                }
                None => missing[l] = true,
            }
        }
    }
}

/// The draws whose byte is below `top`, and those whose byte equals it for which `tie()`
/// says so (called in draw order), in order.
#[inline(always)]
fn candidates(bytes: &[u8], top: u8, lost: &mut Vec<usize>, tie: impl FnMut() -> bool) {
    lost_blocks(bytes, top, tie, |base, mut mask| {
        while mask != 0 {
            lost.push(base + mask.trailing_zeros() as usize);
            mask &= mask - 1;
        }
    });
}

/// [`candidates`] a block of 64 draws at a time: `block(base, mask)` for every block in
/// order (the last one shorter), bit `b` of `mask` set when draw `base + b` is lost, with the
/// ties of the block resolved (in draw order) before the call. Eight bytes at a time as one
/// word: a per-byte comparison without borrows between bytes sets each byte's high bit when
/// the byte is at most `top`, which a multiplication gathers into a byte of the mask.
#[inline(always)]
fn lost_blocks(
    bytes: &[u8],
    top: u8,
    mut tie: impl FnMut() -> bool,
    mut block: impl FnMut(usize, u64),
) {
    const HIGH: u64 = 0x8080_8080_8080_8080;
    const GATHER: u64 = 0x0102_0408_1020_4080;
    let low = u64::from_ne_bytes([(top & 0x7f) | 0x80; 8]);
    let splat = u64::from_ne_bytes([top; 8]);
    let (blocks, rest) = bytes.as_chunks::<64>();
    for (c, bytes) in blocks.iter().enumerate() {
        let (words, _) = bytes.as_chunks::<8>();
        let (mut at_most, mut ties) = (0u64, 0u64);
        for (w, word) in words.iter().enumerate() {
            let x = u64::from_le_bytes(*word);
            // High bit of each byte: its low seven bits are at most `top`'s.
            let d = low - (x & !HIGH);
            let le = if top < 0x80 { d & !x } else { d | !x } & HIGH;
            at_most |= ((le >> 7).wrapping_mul(GATHER) >> 56) << (8 * w);
            // High bit of each byte equal to `top`'s (a zero byte of `x ^ splat`, exactly).
            let e = x ^ splat;
            let zero = !(((e & !HIGH) + !HIGH) | e) & HIGH;
            ties |= ((zero >> 7).wrapping_mul(GATHER) >> 56) << (8 * w);
        }
        // Ties are rare (1/256 per draw): those that `tie` keeps out are dropped.
        let mut mask = at_most;
        let mut scan = ties;
        while scan != 0 {
            let i = scan.trailing_zeros() as usize;
            if !tie() {
                mask &= !(1u64 << i);
            }
            scan &= scan - 1;
        }
        block(c * 64, mask);
    }
    let mut mask = 0u64;
    for (i, &b) in rest.iter().enumerate() {
        if b < top || (b == top && tie()) {
            mask |= 1 << i;
        }
    }
    if !rest.is_empty() {
        block(blocks.len() * 64, mask);
    }
}

/// The stream of a trial's packet losses: its own ChaCha stream of the experiment's seed
/// (`2⁶¹ + trial`), so that a lossless network draws nothing and the other draws of the
/// trial are those of a static run.
pub fn loss_rng(seed: u64, trial: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((1u64 << 61) + trial as u64);
    rng
}

/// The packet losses of one trial: per step the CSR links whose message is lost.
///
/// Link `l` is lost when a uniform 64-bit draw `U` is below `⌊p·2⁶⁴⌋` (probability `p` to
/// within 2⁻⁶⁴). `U`'s top byte comes from one block of bytes per step, one byte per draw in
/// link order (a `fill_bytes` of the stream); only when that byte ties the threshold's top
/// byte (probability 1/256) are its 56 lower bits drawn (`next_u64() >> 8`), after the block
/// and in link order. A draw per directed link in CSR order, or per undirected link `i < j`
/// in `i`'s CSR order when symmetric (both directions lost together). A byte per link
/// instead of a 64-bit uniform makes the stream 8 times shorter; compared a block at a time,
/// the draw is a small part of a step.
pub(crate) struct Losses {
    rng: ChaCha8Rng,
    /// Every message is lost (`p = 1`): nothing is drawn.
    all: bool,
    /// The threshold's top byte and its lower 56 bits.
    top: u8,
    low: u64,
    bytes: Vec<u8>,
    /// Symmetric losses: per undirected link its CSR link `i → j` (`i < j`) and the reverse.
    pairs: Option<(Vec<usize>, Vec<usize>)>,
    lost: Vec<usize>,
}

impl Losses {
    /// `None` on a lossless network.
    pub(crate) fn new(
        net: &Network,
        offsets: &[usize],
        targets: &[usize],
        seed: u64,
        trial: usize,
    ) -> Option<Self> {
        if !net.lossy() {
            return None;
        }
        // Exact: `p` times a power of two, truncated by the cast.
        let t = (net.loss * 18_446_744_073_709_551_616.0) as u64;
        let pairs = net.symmetric.then(|| {
            let (mut fwd, mut rev) = (Vec::new(), Vec::new());
            for i in 0..offsets.len() - 1 {
                for l in offsets[i]..offsets[i + 1] {
                    let j = targets[l];
                    if i < j {
                        let back = targets[offsets[j]..offsets[j + 1]]
                            .binary_search(&i)
                            .expect("an undirected graph");
                        fwd.push(l);
                        rev.push(offsets[j] + back);
                    }
                }
            }
            (fwd, rev)
        });
        let draws = pairs.as_ref().map_or(targets.len(), |p| p.0.len());
        Some(Losses {
            rng: loss_rng(seed, trial),
            all: net.loss >= 1.0,
            top: (t >> 56) as u8,
            low: t & ((1 << 56) - 1),
            bytes: vec![0; draws],
            pairs,
            lost: Vec::new(),
        })
    }

    /// Draws step `k >= 1`'s losses when they are per directed link and not certain, and
    /// calls `block(base, mask)` for every block of 64 links in CSR order (bit `b`: link
    /// `base + b` lost; the same draws, in the same order, as [`Self::draw`]); `false`, with
    /// nothing drawn, for symmetric or certain losses (use [`Self::draw`] then).
    #[inline(always)]
    pub(crate) fn draw_blocks(&mut self, block: impl FnMut(usize, u64)) -> bool {
        if self.all || self.pairs.is_some() {
            return false;
        }
        self.rng.fill_bytes(&mut self.bytes);
        let (top, low, rng) = (self.top, self.low, &mut self.rng);
        lost_blocks(&self.bytes, top, || (rng.next_u64() >> 8) < low, block);
        true
    }

    /// The links lost at step `k >= 1`, in ascending order when the losses are per directed
    /// link; symmetric losses list each undirected link's two directions side by side.
    pub(crate) fn draw(&mut self) -> &[usize] {
        self.lost.clear();
        let draws = self.bytes.len();
        if self.all {
            match &self.pairs {
                None => self.lost.extend(0..draws),
                Some((fwd, rev)) => {
                    for (&a, &b) in fwd.iter().zip(rev) {
                        self.lost.extend([a, b]);
                    }
                }
            }
            return &self.lost;
        }
        self.rng.fill_bytes(&mut self.bytes);
        let (top, low, rng) = (self.top, self.low, &mut self.rng);
        // Ties on the top byte draw the lower bits, in draw order.
        candidates(&self.bytes, top, &mut self.lost, || {
            (rng.next_u64() >> 8) < low
        });
        let lost = &mut self.lost;
        if let Some((fwd, rev)) = &self.pairs {
            let draws = lost.len();
            for m in 0..draws {
                let d = lost[m];
                lost.push(fwd[d]);
                lost.push(rev[d]);
            }
            lost.drain(..draws);
        }
        &self.lost
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngCore, SeedableRng};

    use super::*;

    /// The word-at-a-time comparison picks exactly the bytes below `top` and the ties kept,
    /// in order, for every `top` and lengths that leave a remainder.
    #[test]
    fn candidates_are_the_bytes_at_most_the_threshold() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for len in [0, 7, 64, 200, 1000] {
            let mut bytes = vec![0u8; len];
            rng.fill_bytes(&mut bytes);
            for top in 0..=255u8 {
                // Ties kept alternately, so both outcomes of a tie are checked.
                let mut flip = false;
                let mut got = Vec::new();
                candidates(&bytes, top, &mut got, || {
                    flip = !flip;
                    flip
                });
                let mut flip = false;
                let want: Vec<usize> = (0..len)
                    .filter(|&i| {
                        bytes[i] < top
                            || (bytes[i] == top && {
                                flip = !flip;
                                flip
                            })
                    })
                    .collect();
                assert_eq!(got, want, "len {len}, top {top}");
            }
        }
    }

    /// Links are lost with probability `p` (within 5 standard deviations of the binomial
    /// count), ties on the top byte included (`p = 25.5/256` loses half the ties), and
    /// symmetric losses take both directions of a link together.
    #[test]
    fn links_are_lost_with_probability_p_and_symmetric_losses_in_pairs() {
        // A ring lattice of 500 agents, 4 links each.
        let n = 500;
        let mut offsets = vec![0];
        let mut targets = Vec::new();
        for i in 0..n {
            let mut row: Vec<usize> = [n - 2, n - 1, 1, 2].iter().map(|d| (i + d) % n).collect();
            row.sort_unstable();
            targets.extend(row);
            offsets.push(targets.len());
        }
        for (loss, symmetric) in [
            (0.1, false),
            (25.5 / 256.0, false),
            (0.9, false),
            (0.3, true),
        ] {
            let net = Network {
                loss,
                symmetric,
                ..Network::RELIABLE
            };
            let mut losses = Losses::new(&net, &offsets, &targets, 9, 2).unwrap();
            let (steps, mut count) = (400, 0usize);
            for _ in 0..steps {
                let lost = losses.draw().to_vec();
                count += lost.len();
                if symmetric {
                    for pair in lost.chunks(2) {
                        let (a, b) = (pair[0], pair[1]);
                        let row = |l: usize| offsets.partition_point(|&o| o <= l) - 1;
                        assert_eq!((row(a), targets[a]), (targets[b], row(b)));
                    }
                } else {
                    assert!(lost.windows(2).all(|w| w[0] < w[1]));
                }
            }
            let trials = (steps * targets.len()) as f64;
            let sd = (trials * loss * (1.0 - loss)).sqrt();
            let z = (count as f64 - trials * loss) / sd;
            assert!(
                z.abs() < 5.0,
                "p = {loss}: {count} lost of {trials} (z = {z})"
            );
        }
    }
}
