//! What a kernel reads on an agent's links: the broadcasts straight from the array, patched
//! links beside them, values gathered or masked where links are silent, and the same for
//! several agents side by side (lanes).

use super::*;

/// Neighbour slots read straight from the broadcast array.
pub(crate) struct Direct<'a, const D: usize, H: ?Sized> {
    pub(super) targets: &'a [u32],
    pub(super) y: &'a H,
    pub(super) p: &'a [[f64; D]],
}

impl<const D: usize, H: StateView<D> + ?Sized> Received<D> for Direct<'_, D, H> {
    #[inline(always)]
    fn degree(&self) -> usize {
        self.targets.len()
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [f64; D] {
        self.y.at(self.targets[s] as usize)
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [f64; D] {
        self.p[self.targets[s] as usize]
    }
}

/// The neighbour slots of [`LANES`] consecutive agents of one degree, read straight from
/// the broadcast array.
pub(super) struct DirectLanes<'a, const D: usize, const L: usize> {
    pub(super) targets: [&'a [u32]; L],
    pub(super) slots: usize,
    pub(super) y: &'a [[f64; D]],
    pub(super) p: &'a [[f64; D]],
}

impl<const D: usize, const L: usize> ReceivedLanes<D, L> for DirectLanes<'_, D, L> {
    const PADDED: bool = false;
    #[inline(always)]
    fn slots(&self) -> usize {
        self.slots
    }
    #[inline(always)]
    fn degrees(&self) -> [usize; L] {
        [self.slots; L]
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.y[self.targets[l][s] as usize])
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.p[self.targets[l][s] as usize])
    }
}

/// Neighbour slots of an agent with spoofed (or substituted) links: the honest broadcast,
/// except on the links listed in `special` (sorted by slot).
pub(super) struct Patched<'a, const D: usize, H: ?Sized> {
    pub(super) direct: Direct<'a, D, H>,
    pub(super) special: &'a [(usize, [f64; D])],
}

impl<const D: usize, H: StateView<D> + ?Sized> Received<D> for Patched<'_, D, H> {
    #[inline]
    fn degree(&self) -> usize {
        self.direct.degree()
    }
    #[inline]
    fn get(&self, s: usize) -> [f64; D] {
        match self.special.binary_search_by_key(&s, |e| e.0) {
            Ok(at) => self.special[at].1,
            Err(_) => self.direct.get(s),
        }
    }
    #[inline]
    fn position(&self, s: usize) -> [f64; D] {
        self.direct.position(s)
    }
}

/// A link into an attacked agent: receiver `i`, slot `s`, rank `r` of the sender among the
/// attacked agents.
#[derive(Debug, Clone, Copy)]
pub(super) struct AttackedLink {
    pub(super) i: usize,
    pub(super) slot: usize,
    pub(super) r: usize,
}

/// Neighbour slots of an agent with patched links, copied once into a stack buffer (the
/// common case of a small degree).
pub(super) struct Gathered<'a, const D: usize> {
    pub(super) y: &'a [[f64; D]],
    pub(super) targets: &'a [u32],
    pub(super) p: &'a [[f64; D]],
}

impl<const D: usize> Received<D> for Gathered<'_, D> {
    #[inline(always)]
    fn degree(&self) -> usize {
        self.y.len()
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [f64; D] {
        self.y[s]
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [f64; D] {
        self.p[self.targets[s] as usize]
    }
}

/// Largest degree gathered on the stack.
pub(super) const GATHER: usize = 12;

/// Largest degree whose links in use are gathered on the stack when some are left out.
pub(super) const COMPACT: usize = 64;

/// The links in use of an agent of a larger degree, some left out: slot `s` is the `s`-th
/// link in use.
pub(super) struct Masked<'a, const D: usize> {
    pub(super) row: &'a [[f64; D]],
    pub(super) targets: &'a [u32],
    pub(super) slots: &'a [usize],
    pub(super) p: &'a [[f64; D]],
}

impl<const D: usize> Received<D> for Masked<'_, D> {
    fn degree(&self) -> usize {
        self.slots.len()
    }
    fn get(&self, s: usize) -> [f64; D] {
        self.row[self.slots[s]]
    }
    fn position(&self, s: usize) -> [f64; D] {
        self.p[self.targets[self.slots[s]] as usize]
    }
}

/// The delivered links of [`LANES`] consecutive agents of one degree (`links`, their links
/// in CSR order), side by side.
pub(super) struct LinkLanes<'a, const D: usize, const L: usize> {
    pub(super) links: &'a [[f64; D]],
    pub(super) targets: [&'a [u32]; L],
    pub(super) slots: usize,
    pub(super) p: &'a [[f64; D]],
}

impl<const D: usize, const L: usize> ReceivedLanes<D, L> for LinkLanes<'_, D, L> {
    const PADDED: bool = false;
    #[inline(always)]
    fn slots(&self) -> usize {
        self.slots
    }
    #[inline(always)]
    fn degrees(&self) -> [usize; L] {
        [self.slots; L]
    }
    #[inline(always)]
    fn get(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.links[l * self.slots + s])
    }
    #[inline(always)]
    fn position(&self, s: usize) -> [[f64; D]; L] {
        std::array::from_fn(|l| self.p[self.targets[l][s] as usize])
    }
}
