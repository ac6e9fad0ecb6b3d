//! Evaluating a loaded animation allocates nothing once a thread has evaluated it once
//! (a counting global allocator in this test binary).

#[path = "loaders_common/mod.rs"]
mod common;

use dynray::io::{self, LoadOptions};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts calls on the current thread.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

#[test]
fn evaluation_does_not_allocate_per_frame() {
    let dir = common::assets();
    for f in [
        "khronos_Fox/Fox.glb",
        "khronos_CesiumMan/CesiumMan.glb",
        "threejs_RobotExpressive/RobotExpressive.glb",
        "bevy_multiple_morph_target_meshes/multiple_morph_target_meshes.gltf",
        "khronos_CesiumMilkTruck/CesiumMilkTruck.glb",
    ] {
        let scene = io::load_scene(dir.join(f), &LoadOptions::default()).unwrap();
        let mut frame = scene.frame();
        scene.evaluate(0.1, &mut frame);
        let before = allocs();
        for k in 0..50 {
            scene.evaluate(scene.time_range().1 * k as f32 / 49.0, &mut frame);
        }
        assert_eq!(allocs() - before, 0, "{f}: evaluation allocated");
        assert_eq!(frame.positions().len(), scene.animation().vertex_count());
    }
}
