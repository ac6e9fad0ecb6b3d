/// Traversal counters, filled only when the `stats` feature is on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Rays traced.
    pub rays: u64,
    /// Traversal steps (nodes or grid slices entered).
    pub steps: u64,
    /// Cells or leaves visited.
    pub cells: u64,
    /// Ray–triangle tests (one per ray and triangle; a 4-wide test counts its active lanes).
    pub tri_tests: u64,
    /// Triangle tests skipped because the mailbox said it was already tested.
    pub mailbox_hits: u64,
    /// Triangles culled by a frustum test before any ray test.
    pub culled: u64,
    /// Sum of entry-point depths (frustum traversal).
    pub entry_depth: u64,
    /// Packets or frusta that fell back to per-ray traversal.
    pub fallbacks: u64,
}

impl Counters {
    /// Adds `o` to `self`.
    pub fn add(&mut self, o: &Counters) {
        self.rays += o.rays;
        self.steps += o.steps;
        self.cells += o.cells;
        self.tri_tests += o.tri_tests;
        self.mailbox_hits += o.mailbox_hits;
        self.culled += o.culled;
        self.entry_depth += o.entry_depth;
        self.fallbacks += o.fallbacks;
    }
}

/// Per-thread scratch state of a structure. It owns the thread's [`Counters`].
pub trait Scratch: Default + Send {
    /// The counters.
    fn counters(&self) -> &Counters;
    /// The counters, mutably.
    fn counters_mut(&mut self) -> &mut Counters;
}

impl Scratch for Counters {
    fn counters(&self) -> &Counters {
        self
    }
    fn counters_mut(&mut self) -> &mut Counters {
        self
    }
}
