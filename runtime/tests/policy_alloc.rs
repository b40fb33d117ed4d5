//! The frozen actor allocates nothing per call (a real-time loop must not touch the heap).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::policy::{FrozenActor, synthetic_policy};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn act_does_not_allocate() {
    let spec = ObservationSpec::paper(12);
    let mut actor = FrozenActor::new(&synthetic_policy(spec, &[512, 512, 512], 3), "t").unwrap();
    let obs = vec![0.25f32; spec.dims()];
    let first = actor.act(&obs).unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut last = [0.0; 2];
    for _ in 0..100 {
        last = actor.act(&obs).unwrap();
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations during 100 calls");
    assert_eq!(first, last, "deterministic");
}
