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
//! spare layers are fitted to it (those far larger than its widest stage set aside, the others
//! cut down to that room, and only its plan's bytes of them handed to it; none for a solve
//! that checkpoints); a layer too small for a stage is replaced; at its end the solve leaves
//! its plan's bytes at most. The layers set aside are kept for a later solve of their shape
//! (the whole-window solve after a narrower tube pass, in a loop of plans) as long as they and
//! the solve's plan fit the solver's memory limit together; before a solve that checkpoints
//! (a long route's, at that limit) they are released. A caller with more work between two
//! solves (a tube pass' trajectory) fits the workspace to the next solve first
//! ([`super::DynamicProgramming::fit_workspace`]).

use super::Layer;

/// A spare layer is reused only by a solve whose widest stage needs at least 1 / this of its
/// room; a layer larger still is released rather than cut down.
const REUSED_ROOM_RATIO: usize = 2;

/// Value layers and the stage buffer of earlier solves, for the next
/// ([`super::DynamicProgramming::solve_in`]).
#[derive(Debug, Default)]
pub struct DpWorkspace {
    /// Spare layers for the next solve (fitted to it: [`Self::fit`]).
    layers: Vec<Layer>,
    /// Layers the next solve does not take, held for a later one within the memory limit.
    aside: Vec<Layer>,
    q: Vec<f64>,
}

impl DpWorkspace {
    /// An empty workspace: its first solve maps its memory as a solve without one does.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bytes it holds: the capacity of its layers (those set aside too) and of its stage
    /// buffer.
    pub fn bytes(&self) -> usize {
        layer_bytes(&self.layers)
            + layer_bytes(&self.aside)
            + self.q.capacity() * std::mem::size_of::<f64>()
    }

    /// Bytes of the layers set aside for a later solve.
    pub fn aside_bytes(&self) -> usize {
        layer_bytes(&self.aside)
    }

    /// Fits the workspace to a solve whose layers take at most `budget` bytes and whose widest
    /// stage needs room for `widest` values, with `aside_room` bytes left for layers it does
    /// not take: a layer more than [`REUSED_ROOM_RATIO`] times that room is set aside whole
    /// (cut down, its freed tail would leave the allocator's memory in pieces too small for
    /// the next large solve's layers: 74 k page faults a plan in a loop of 8 km plans, against
    /// 41 k without a workspace), the others are cut down to the room where larger, and only
    /// the largest within the budget are handed to the solve; of the rest, the largest within
    /// `aside_room` are held aside, the others released.
    pub(super) fn fit(&mut self, budget: usize, widest: usize, aside_room: usize) {
        // Every layer held is a candidate, those set aside for an earlier solve too.
        let mut held = std::mem::take(&mut self.layers);
        held.append(&mut self.aside);
        let (reusable, mut left): (Vec<Layer>, Vec<Layer>) = held
            .into_iter()
            .partition(|l| l.values.capacity() <= REUSED_ROOM_RATIO * widest.max(1));
        self.layers = reusable;
        for l in &mut self.layers {
            if l.values.capacity() > widest {
                l.values.clear();
                l.values.shrink_to(widest);
            }
        }
        left.extend(self.trim(budget));
        self.aside = left;
        // Released beyond the room: nothing is handed over from them.
        drop(self.trim_aside(aside_room));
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
    /// solve's plan: spare layers of an earlier solve that it did not reuse are released; those
    /// set aside before it stay).
    pub(super) fn keep(
        &mut self,
        layers: impl IntoIterator<Item = Layer>,
        q: Vec<f64>,
        budget: usize,
    ) {
        self.layers.extend(layers);
        drop(self.trim(budget));
        self.q = q;
    }

    /// The smallest layers beyond `budget` bytes, taken out; the rest left in ascending room
    /// (a solve pops the largest first).
    fn trim(&mut self, budget: usize) -> Vec<Layer> {
        trim_to(&mut self.layers, budget)
    }

    /// Takes out of the layers set aside those that do not fit in `budget` bytes, the largest
    /// kept first.
    fn trim_aside(&mut self, budget: usize) -> Vec<Layer> {
        self.aside
            .sort_by_key(|l| std::cmp::Reverse(l.values.capacity()));
        let mut held = 0usize;
        let (kept, released) = std::mem::take(&mut self.aside).into_iter().partition(|l| {
            let bytes = l.values.capacity() * super::VALUE_BYTES;
            let fits = held + bytes <= budget;
            if fits {
                held += bytes;
            }
            fits
        });
        self.aside = kept;
        released
    }
}

/// Bytes the values of `layers` have room for.
fn layer_bytes(layers: &[Layer]) -> usize {
    layers
        .iter()
        .map(|l| l.values.capacity() * super::VALUE_BYTES)
        .sum()
}

/// Takes the smallest of `layers` beyond `budget` bytes out of it, leaving the rest in
/// ascending room.
fn trim_to(layers: &mut Vec<Layer>, budget: usize) -> Vec<Layer> {
    layers.sort_by_key(|l| l.values.capacity());
    let mut held = 0usize;
    let keep_from = layers
        .iter()
        .rposition(|l| {
            held += l.values.capacity() * super::VALUE_BYTES;
            held > budget
        })
        .map_or(0, |i| i + 1);
    layers.drain(..keep_from).collect()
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
        ws.fit(280, 1000, 0);
        let taken = ws.take_layers();
        let caps: Vec<usize> = taken.iter().map(|l| l.values.capacity()).collect();
        assert_eq!(caps, vec![30, 40]);
        assert_eq!(ws.bytes(), 0);
        // A finished solve leaves only its budget: the layer of 40 values fits 160 bytes.
        ws.keep(taken, Vec::new(), 160);
        assert_eq!(ws.bytes(), 160);
        ws.fit(0, 1000, 0);
        assert!(ws.take_layers().is_empty());
    }

    #[test]
    fn spare_layers_are_cut_to_the_widest_stage_before_the_budget_counts_them() {
        let mut ws = four_layers();
        // Cut to 25 values each, three of them fit 300 bytes: 25, 25 and 20 (not 10).
        ws.fit(300, 25, 0);
        let taken = ws.take_layers();
        let caps: Vec<usize> = taken.iter().map(|l| l.values.capacity()).collect();
        assert_eq!(caps, vec![20, 25, 25]);
    }

    #[test]
    fn layers_a_solve_does_not_take_are_set_aside_within_the_room_and_come_back_later() {
        let mut ws = four_layers();
        // Room for 10 values: the layers of 30 and 40 are far too large for the solve, 20 is
        // cut down to 10; 10 + 10 values fit 80 bytes. Aside, 120 bytes: the 40 alone (160) is
        // too large, the 30 (120) fits.
        ws.fit(80, 10, 120);
        assert_eq!(ws.aside_bytes(), 120);
        let caps: Vec<usize> = ws
            .take_layers()
            .iter()
            .map(|l| l.values.capacity())
            .collect();
        assert_eq!(caps, vec![10, 10]);
        // A wider solve later gets the layer set aside back.
        ws.fit(400, 30, 0);
        assert_eq!(ws.aside_bytes(), 0);
        let caps: Vec<usize> = ws
            .take_layers()
            .iter()
            .map(|l| l.values.capacity())
            .collect();
        assert_eq!(caps, vec![30]);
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
