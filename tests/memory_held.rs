//! What a built structure reports as `memory_bytes` is what it keeps on the heap: a counting
//! global allocator in this test binary measures the live bytes a build leaves behind.

use dynray::procedural::Procedural;
use dynray::{Accel, KdMode, KdTreeAccel, SpaceTimeKd, SpaceTimeParams};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::sync::Mutex;

struct Counting;

/// Live heap bytes of the whole process (all threads: rayon's workers build too).
static LIVE: AtomicIsize = AtomicIsize::new(0);

// SAFETY: forwards to the system allocator; only adds up the sizes of live blocks.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            LIVE.fetch_add(l.size() as isize, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size() as isize, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        let q = unsafe { System.realloc(p, l, n) };
        if !q.is_null() {
            LIVE.fetch_add(n as isize - l.size() as isize, Ordering::Relaxed);
        }
        q
    }
}

#[global_allocator]
static A: Counting = Counting;

fn live() -> isize {
    LIVE.load(Ordering::Relaxed)
}

/// Held by each test from its first allocation to its last: the counter sees the whole
/// process, so two tests running at once would count each other's buffers.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn alone() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Live bytes `build` leaves behind with what it returns, and what it returns. `build` runs
/// once before, so lazily created state (rayon's pool, its queues) is not counted.
fn held<T>(build: impl Fn() -> T) -> (usize, T) {
    drop(build());
    let before = live();
    let t = build();
    ((live() - before) as usize, t)
}

/// `|held − reported| ≤ 1 % + 16 KiB` (rayon's queues may grow or shrink by a few blocks).
fn close(what: &str, held: usize, reported: usize) {
    let slack = reported / 100 + (16 << 10);
    println!("{what}: held {held} B, memory_bytes {reported} B");
    assert!(
        held.abs_diff(reported) <= slack,
        "{what}: the build keeps {held} B on the heap, memory_bytes says {reported} B"
    );
}

/// The space-time kd-tree is built once: its cluster trees keep their nodes and references
/// only, not the builder's scratch, and `memory_bytes` counts every buffer it keeps.
#[test]
fn a_space_time_tree_holds_what_memory_bytes_counts() {
    let _alone = alone();
    let scene = Procedural::Twister.build(6_000, 5).expect("scene");
    for segment_frames in [0, 8] {
        let params = SpaceTimeParams {
            sampled_frames: 17,
            segment_frames,
            ..SpaceTimeParams::default()
        };
        let (bytes, st) = held(|| SpaceTimeKd::build(&scene, params).expect("build"));
        assert!(st.trees().len() + st.segments().len() > 1);
        close(
            &format!("spacetime, segments of {segment_frames}"),
            bytes,
            st.memory_bytes(),
        );
    }
}

/// The per-frame kd-tree keeps its builder's scratch to reuse it, and counts it.
#[test]
fn a_per_frame_kd_tree_counts_its_builder_scratch() {
    let _alone = alone();
    let scene = Procedural::Twister.build(6_000, 5).expect("scene");
    let frame = scene.frame();
    let (bytes, (acc, st)) = held(|| {
        let mut acc = KdTreeAccel::new(KdMode::Frustum);
        let st = acc.update(&frame).expect("build");
        (acc, st)
    });
    assert!(acc.scratch.memory_bytes() > 0);
    close("kdtree", bytes, st.memory_bytes);
}
