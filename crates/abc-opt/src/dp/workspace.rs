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
//! A workspace holds, after a solve, no more layers than that solve's plan allows: a solve
//! takes spare layers only up to its plan's bytes, cuts a layer it takes down to the room its
//! stage is given (a layer too small is replaced), and keeps at its end only its plan's bytes.
//! During a solve, the earlier solves' layers it has not yet reused are held beside its own.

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

    /// The spare layers for a solve whose layers take at most `budget` bytes, the largest
    /// first: those beyond the budget are released.
    pub(super) fn take_layers(&mut self, budget: usize) -> Vec<Layer> {
        self.trim(budget);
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

    #[test]
    fn a_solve_takes_spare_layers_up_to_its_budget_the_largest_first() {
        let mut ws = DpWorkspace::new();
        ws.keep(
            [layer(10), layer(40), layer(20), layer(30)],
            Vec::new(),
            400,
        );
        assert_eq!(ws.bytes(), 100 * 4);
        // 40 + 30 values fit 280 bytes; 20 more would not.
        let taken = ws.take_layers(280);
        let caps: Vec<usize> = taken.iter().map(|l| l.values.capacity()).collect();
        assert_eq!(caps, vec![30, 40]);
        assert_eq!(ws.bytes(), 0);
        ws.keep(taken, Vec::new(), 160);
        assert_eq!(
            ws.bytes(),
            160,
            "only the layer of 40 values fits 160 bytes"
        );
        assert!(ws.take_layers(0).is_empty());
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
