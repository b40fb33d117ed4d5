//! The frozen actor at the paper's size (ours-24: 136 → 3 × 512 → 2), one observation per call,
//! against the same forward pass written with nalgebra `DMatrix × DVector` as the baseline; and
//! once more with the core's caches overwritten before every call, as SLAM's frame overwrites
//! them in the robot's loop.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::policy::{Activation, FrozenActor, synthetic_policy};
use std::hint::black_box;
use std::time::Duration;

/// Written before each cold call: twice a 2-4 MB per-core L2, about what one 640×480 frame's
/// pyramid, descriptors and map lookups touch.
const EVICT_BYTES: usize = 8 << 20;
/// Bytes between the eviction buffer's writes (one per cache line).
const CACHE_LINE_BYTES: usize = 64;

fn bench(c: &mut Criterion) {
    let spec = ObservationSpec::paper(12);
    let body = synthetic_policy(spec, &[512, 512, 512], 1);
    let mut actor = FrozenActor::new(&body, "bench").unwrap();
    let obs: Vec<f32> = (0..spec.dims()).map(|i| ((i * 37 % 101) as f32 / 101.0) - 0.3).collect();
    let mats: Vec<(DMatrix<f32>, DVector<f32>, Activation)> = body
        .layers
        .iter()
        .map(|l| {
            // weight is row-major [in, out]; y = Wᵀ x with W as an (in × out) matrix.
            let w = DMatrix::from_row_slice(l.inputs as usize, l.outputs as usize, &l.weight).transpose();
            (w, DVector::from_column_slice(&l.bias), l.activation)
        })
        .collect();
    let x0 = DVector::from_column_slice(&obs);
    let mut group = c.benchmark_group("actor 136-512x3-2");
    group.bench_function("frozen actor", |b| b.iter(|| black_box(actor.act(black_box(&obs)))));
    group.bench_function("nalgebra DMatrix baseline", |b| {
        b.iter(|| {
            let mut x = x0.clone();
            for (w, bias, act) in &mats {
                x = w * &x + bias;
                match act {
                    Activation::Relu => x.apply(|v| *v = v.max(0.0)),
                    Activation::Tanh => x.apply(|v| *v = v.tanh()),
                    Activation::Linear => {}
                }
            }
            black_box(x)
        })
    });
    group.finish();

    let mut evict = vec![0u8; EVICT_BYTES];
    let mut round = 0u8;
    let mut cold = c.benchmark_group("actor 136-512x3-2, caches overwritten before each call");
    cold.sample_size(20).measurement_time(Duration::from_secs(2));
    cold.bench_function("frozen actor", |b| {
        b.iter_batched(
            || {
                round = round.wrapping_add(1);
                evict.iter_mut().step_by(CACHE_LINE_BYTES).for_each(|v| *v = v.wrapping_add(round));
                black_box(&evict);
            },
            |()| black_box(actor.act(black_box(&obs))),
            BatchSize::PerIteration,
        )
    });
    cold.finish();

    // A quarter of the weights (fits in L2): separates compute from memory bandwidth.
    let small = synthetic_policy(spec, &[256, 256, 256], 2);
    let mut small_actor = FrozenActor::new(&small, "bench").unwrap();
    c.bench_function("actor 136-256x3-2/frozen actor", |b| b.iter(|| black_box(small_actor.act(black_box(&obs)))));
}

criterion_group!(benches, bench);
criterion_main!(benches);
