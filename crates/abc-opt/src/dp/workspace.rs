//! Memory DP solves in, kept from one solve for the next.
//!
//! A solve's value layers are large (the 8 km hill's whole table: 161 layers of 1.9 MB), and
//! memory the allocator maps afresh costs the kernel a page fault per 4 KiB page on its first
//! write (≈ 2.3 µs each on the development VM). A process that solves again (a tube pass after
//! the whole-window solve, rh-dp's replans, a benchmark's loop) frees its layers in between,
//! and the allocator hands the pages back to the kernel: on the 8 km hill that was about a
//! fifth of a solve's time (docs/performance.md). A [`DpWorkspace`] keeps a solve's layers and
//! its stage buffer for the next solve given the same workspace, which writes over them.
//!
//! A solve that keeps its whole table takes the workspace's layers as they are, a layer larger
//! than its stage too (a tube pass writes its narrow stages into the whole-window solve's
//! layers, whose pages are mapped already), and the workspace holds them up to the solver's
//! memory limit, so that the whole-window solve of the next plan finds them again. Cutting a
//! layer down instead would leave the allocator's memory in pieces too small for the next
//! large solve's layers (74 k page faults a plan in a loop of 8 km plans, against 41 k without
//! a workspace). A solve that checkpoints (a long route's, at its memory limit) takes none: the
//! workspace releases its layers first. A caller with more work between two solves (a tube
//! pass' trajectory) fits the workspace to the next solve first
//! ([`super::DynamicProgramming::fit_workspace`]).

use super::Layer;

/// Value layers and the stage buffer of earlier solves, for the next
/// ([`super::DynamicProgramming::solve_in`]).
#[derive(Debug, Default)]
pub struct DpWorkspace {
    layers: Vec<Layer>,
    q: Vec<f64>,
}

impl DpWorkspace {
    /// An empty workspace: its first solve maps its memory as a solve without one does.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bytes it holds: the capacity of its layers and of its stage buffer.
    pub fn bytes(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.values.capacity() * super::VALUE_BYTES)
            .sum::<usize>()
            + self.q.capacity() * std::mem::size_of::<f64>()
    }

    /// Fits the workspace to a solve that may hold `hold` bytes of layers and writes at most
    /// `count` of them: the largest `count` within those bytes are kept for it, the others
    /// released (all of them for `hold` = 0). So a solve never holds more layers than it has
    /// stages to write, a spare one or one it makes anew: while it replaces the workspace's
    /// layers that are too small, what it holds stays within its stages' count of the larger.
    pub(super) fn fit(&mut self, hold: usize, count: usize) {
        self.trim(hold);
        let extra = self.layers.len().saturating_sub(count);
        // In ascending room after the trim: the smallest go.
        self.layers.drain(..extra);
    }

    /// The spare layers for a solve (fitted to it first, [`Self::fit`]).
    pub(super) fn take_layers(&mut self) -> Vec<Layer> {
        std::mem::take(&mut self.layers)
    }

    /// The stage buffer (empty the first time).
    pub(super) fn take_buffer(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.q)
    }

    /// Keeps a finished solve's layers and stage buffer, the largest layers within `hold`
    /// bytes (what the next solve may be lent: [`Self::fit`]).
    pub(super) fn keep(
        &mut self,
        layers: impl IntoIterator<Item = Layer>,
        q: Vec<f64>,
        hold: usize,
    ) {
        self.layers.extend(layers);
        self.trim(hold);
        self.q = q;
    }

    /// Releases the smallest layers beyond `budget` bytes; the rest in ascending room (a solve
    /// pops the largest first).
    fn trim(&mut self, budget: usize) {
        let layers = &mut self.layers;
        layers.sort_by_key(|l| l.values.capacity());
        let mut held = 0usize;
        let keep_from = layers
            .iter()
            .rposition(|l| {
                held += l.values.capacity() * super::VALUE_BYTES;
                held > budget
            })
            .map_or(0, |i| i + 1);
        layers.drain(..keep_from);
    }
}

/// Makes `values` room for `len` values, empty. A layer too small is replaced by one of
/// `room` values (at least `len`); a larger one is cut down to that room unless `keep_larger`
/// (a solve that keeps its whole table writes into a larger layer as it is).
pub(super) fn ready(values: &mut Vec<f32>, len: usize, room: usize, keep_larger: bool) {
    values.clear();
    if values.capacity() < len {
        *values = Vec::with_capacity(room.max(len));
    } else if !keep_larger && values.capacity() > room.max(len) {
        values.shrink_to(room.max(len));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(values: usize) -> Layer {
        Layer {
            offset: 0.0,
            values: Vec::with_capacity(values),
        }
    }

    /// A workspace holding layers of 10, 40, 20 and 30 values (400 bytes).
    fn four_layers() -> DpWorkspace {
        let mut ws = DpWorkspace::new();
        ws.keep(
            [layer(10), layer(40), layer(20), layer(30)],
            Vec::new(),
            400,
        );
        ws
    }

    #[test]
    fn a_solve_is_lent_the_largest_layers_within_what_it_may_hold() {
        let mut ws = four_layers();
        assert_eq!(ws.bytes(), 100 * 4);
        // 40 + 30 values fit 280 bytes; 20 more would not.
        ws.fit(280, 4);
        let taken = ws.take_layers();
        let caps: Vec<usize> = taken.iter().map(|l| l.values.capacity()).collect();
        assert_eq!(caps, vec![30, 40]);
        assert_eq!(ws.bytes(), 0);
        // A finished solve leaves only what the next may hold: the layer of 40 values.
        ws.keep(taken, Vec::new(), 160);
        assert_eq!(ws.bytes(), 160);
        // A solve that checkpoints holds none.
        ws.fit(0, 4);
        assert!(ws.take_layers().is_empty());
    }

    #[test]
    fn a_solve_is_lent_no_more_layers_than_it_writes() {
        let mut ws = four_layers();
        ws.fit(400, 2);
        let caps: Vec<usize> = ws
            .take_layers()
            .iter()
            .map(|l| l.values.capacity())
            .collect();
        assert_eq!(caps, vec![30, 40]);
    }

    #[test]
    fn a_layer_is_replaced_when_too_small_and_cut_down_only_when_asked() {
        let mut v: Vec<f32> = Vec::with_capacity(1000);
        v.extend([1.0; 10]);
        ready(&mut v, 100, 200, false);
        assert!(v.is_empty());
        assert!(
            v.capacity() >= 100 && v.capacity() <= 200,
            "{}",
            v.capacity()
        );
        ready(&mut v, 300, 0, false);
        assert!(v.capacity() >= 300);
        let mut v: Vec<f32> = Vec::with_capacity(1000);
        ready(&mut v, 100, 100, true);
        assert!(v.is_empty() && v.capacity() >= 1000, "{}", v.capacity());
    }
}
