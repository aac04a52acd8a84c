use super::*;

/// Worker buffers per plan, indexed by rayon thread index modulo this: more than any pool
/// here has threads, so no two workers share one (buffers are allocated on first use).
pub(super) const SCRATCH_SLOTS: usize = 64;

/// One worker's buffers, all structure-of-arrays (component `c` of a row is a contiguous run):
/// the window of transposed node rows, the ring of site-row fluxes, a block of slot values,
/// the gather accumulator, and a block of jets and fluxes for kinds that run site by site.
pub(super) struct Scratch<T, const M: usize, const N: usize> {
    /// The window of transposed node rows ([`NodeRows`]) for one potential's own pass.
    pub(super) nodes: Vec<T>,
    /// The site ring: site row `rho` of window `w` of ring slot `s`, component `c`, at
    /// [`Layout::ring_row`].
    pub(super) ring: Vec<T>,
    /// Slot `s` of a block, component `c`: `(s * N + c) * BATCH`.
    pub(super) values: Vec<T>,
    /// Each evaluation's site densities over a band, for the rows' energies: evaluation `k`
    /// of a kind at `k * band * padded_row`, places as in a window of the site ring.
    pub(super) densities: Vec<T>,
    /// The energies of a band's rows.
    pub(super) band_energy: Vec<T>,
    /// One row of force, component `c` of the row's node `j` at `c * row_len + j`.
    pub(super) acc: Vec<T>,
    pub(super) jets: Vec<Jet<T, M, N>>,
    pub(super) rests: Vec<Jet<T, M, N>>,
    pub(super) fluxes: Vec<Flux<T, M, N>>,
}

/// The lengths of a worker's buffers.
#[derive(Clone, Copy)]
pub(super) struct ScratchLen {
    pub(super) nodes: usize,
    pub(super) ring: usize,
    pub(super) values: usize,
    pub(super) densities: usize,
    pub(super) acc: usize,
}

impl<T: Real, const M: usize, const N: usize> Scratch<T, M, N> {
    pub(super) fn empty() -> Self {
        Self {
            nodes: Vec::new(),
            ring: Vec::new(),
            values: Vec::new(),
            densities: Vec::new(),
            band_energy: Vec::new(),
            acc: Vec::new(),
            jets: Vec::new(),
            rests: Vec::new(),
            fluxes: Vec::new(),
        }
    }

    pub(super) fn ensure(&mut self, len: ScratchLen) {
        let fit = |v: &mut Vec<T>, n: usize| {
            if v.len() != n {
                v.clear();
                v.resize(n, T::ZERO);
            }
        };
        fit(&mut self.nodes, len.nodes);
        fit(&mut self.ring, len.ring);
        fit(&mut self.values, len.values);
        fit(&mut self.densities, len.densities);
        fit(&mut self.acc, len.acc);
        if self.jets.len() != BLOCK {
            self.jets = vec![Jet::zero(); BLOCK];
            self.rests = vec![Jet::zero(); BLOCK];
            self.fluxes = vec![Flux::zero(); BLOCK];
        }
    }
}
