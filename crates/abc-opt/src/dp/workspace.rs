//! Memory DP solves in, kept from one solve for the next.
//!
//! A solve's value layers are large (the 8 km hill's whole table: 161 layers of 1.9 MB), and
//! memory the allocator maps afresh costs the kernel a page fault per 4 KiB page on its first
//! write. A process that solves again (a tube pass after the whole-window solve, rh-dp's
//! replans, a benchmark's loop) frees its layers in between, and the allocator hands the pages
//! back to the kernel: on the 8 km hill that was about a fifth of a solve's time
//! (docs/performance.md). A [`DpWorkspace`] keeps a solve's layers and its stage buffer for the
//! next solve given the same workspace, which writes over them.
//!
//! A workspace never lets a solve hold more layers than its plan allows: before the solve its
//! spare layers are fitted to it (those far larger than its widest stage released, the others
//! cut down to that room, and only its plan's bytes of them kept; none for a solve that
//! checkpoints); a layer too small for a stage is replaced; at its end the solve leaves its
//! plan's bytes at most. A caller with more work between two solves (a tube pass' trajectory)
//! fits the workspace to the next solve first ([`super::DynamicProgramming::fit_workspace`]),
//! so that the memory the earlier solve leaves is not held beside that work.

use super::Layer;

/// A spare layer is reused only by a solve whose widest stage needs at least 1 / this of its
/// room; a layer larger still is released rather than cut down.
const REUSED_ROOM_RATIO: usize = 2;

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

    /// Fits the workspace to a solve whose layers take at most `budget` bytes and whose widest
    /// stage needs room for `widest` values: a layer more than [`REUSED_ROOM_RATIO`] times
    /// that room is released (cut down, its freed tail would leave the allocator's memory in
    /// pieces too small for the next large solve's layers: 74 k page faults a plan in a loop
    /// of 8 km plans, against 41 k without a workspace), the others are cut down to the room
    /// where larger, and only the largest within the budget are kept.
    pub(super) fn fit(&mut self, budget: usize, widest: usize) {
        self.layers
            .retain(|l| l.values.capacity() <= REUSED_ROOM_RATIO * widest.max(1));
        for l in &mut self.layers {
            if l.values.capacity() > widest {
                l.values.clear();
                l.values.shrink_to(widest);
            }
        }
        self.trim(budget);
    }

    /// The spare layers for a solve (fitted to it first, [`Self::fit`]).
    pub(super) fn take_layers(&mut self) -> Vec<Layer> {
        std::mem::take(&mut self.layers)
    }

    /// The stage buffer (empty the first time).
    pub(super) fn take_buffer(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.q)
    }

    /// Keeps a finished solve's layers and stage buffer, its layers up to `budget` bytes (the
    /// solve's plan: spare layers of an earlier solve that it did not reuse are released).
    pub(super) fn keep(
        &mut self,
        layers: impl IntoIterator<Item = Layer>,
        q: Vec<f64>,
        budget: usize,
    ) {
        self.layers.extend(layers);
        self.trim(budget);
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

/// Makes `values` room for `room` values (at least `len`), empty: a layer taken from a
/// workspace larger than its stage's room is cut down to it, so that the layers a solve holds
/// take what its plan counts.
pub(super) fn ready(values: &mut Vec<f32>, len: usize, room: usize) {
    values.clear();
    if values.capacity() < len {
        *values = Vec::with_capacity(room.max(len));
    } else if values.capacity() > room.max(len) {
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
    fn a_solve_takes_spare_layers_up_to_its_budget_the_largest_first() {
        let mut ws = four_layers();
        assert_eq!(ws.bytes(), 100 * 4);
        // 40 + 30 values fit 280 bytes; 20 more would not.
        ws.fit(280, 1000);
        let taken = ws.take_layers();
        let caps: Vec<usize> = taken.iter().map(|l| l.values.capacity()).collect();
        assert_eq!(caps, vec![30, 40]);
        assert_eq!(ws.bytes(), 0);
        // A finished solve leaves only its budget: the layer of 40 values fits 160 bytes.
        ws.keep(taken, Vec::new(), 160);
        assert_eq!(ws.bytes(), 160);
        ws.fit(0, 1000);
        assert!(ws.take_layers().is_empty());
    }

    #[test]
    fn spare_layers_are_cut_to_the_widest_stage_before_the_budget_counts_them() {
        let mut ws = four_layers();
        // Cut to 25 values each, three of them fit 300 bytes: 25, 25 and 20 (not 10).
        ws.fit(300, 25);
        let taken = ws.take_layers();
        let caps: Vec<usize> = taken.iter().map(|l| l.values.capacity()).collect();
        assert_eq!(caps, vec![20, 25, 25]);
    }

    #[test]
    fn a_taken_layer_is_cut_to_its_stage_room() {
        let mut v: Vec<f32> = Vec::with_capacity(1000);
        v.extend([1.0; 10]);
        ready(&mut v, 100, 200);
        assert!(v.is_empty());
        assert!(
            v.capacity() >= 100 && v.capacity() <= 200,
            "{}",
            v.capacity()
        );
        ready(&mut v, 300, 0);
        assert!(v.capacity() >= 300);
    }
}
