//! criterion benchmarks of the per-sample kernels and the batch driver (cargo bench).
//!
//! Run: `cargo bench --bench kernels` (from the repository root). Each kernel is timed on a
//! fixed pool of realistic samples so that branch prediction sees real variety; `mc` times one
//! 16384-sample block of the illustrative crash3 study on one thread.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use crashmc_core::batch::{self, Col};
use crashmc_core::crash3::{self, Crash3Input, Profiles};
use crashmc_core::crush::{self, Face};
use crashmc_core::energy::{self, Contact};
use crashmc_core::momentum::{self, MomentumInput, RatioMode};

#[path = "inputs.rs"]
mod inputs;
use inputs::{energy_pool, example_study, momentum_pool, DEPTHS, POOL, POSITIONS};

fn kernels(c: &mut Criterion) {
    let mut g = c.benchmark_group("kernel");
    g.throughput(Throughput::Elements(POOL as u64));
    let mp = momentum_pool();
    g.bench_function("momentum", |b| {
        b.iter(|| for s in &mp { black_box(momentum::solve(black_box(s), RatioMode::FractionOfCritical)); })
    });
    let ep = energy_pool();
    g.bench_function("energy_pinned", |b| {
        b.iter(|| for s in &ep { black_box(energy::solve(black_box(s), Contact::Pinned)); })
    });
    g.bench_function("energy_sideswipe", |b| {
        b.iter(|| for s in &ep { black_box(energy::solve(black_box(s), Contact::Sideswipe)); })
    });
    let scales: Vec<f64> = (0..POOL).map(|i| 0.5 + i as f64 / POOL as f64).collect();
    g.bench_function("crush_energy_centroid_6pt", |b| {
        b.iter(|| {
            for &k in &scales {
                let d = DEPTHS.map(|x| x * k);
                black_box(crush::energy_sample(&d, &POSITIONS, 5e4, 1e6, 0.2));
                black_box(crush::centroid_sample(&d, &POSITIONS));
            }
        })
    });
    let cp: Vec<Crash3Input> = ep
        .iter()
        .map(|e| Crash3Input {
            m1: e.m1, m2: e.m2, k1: e.k1, k2: e.k2, width1: 1.8, a1: 1.9, b1: 2.6, width2: 1.75, a2: 1.7, b2: 2.4,
            A1: 5.2e4, B1: 1.1e6, A2: 4e4, B2: 8.5e5, theta_e: 0.25, theta: -2.6 + 0.2 * e.theta_e, e: e.e,
            omega1: 0.0, omega2: 0.0,
        })
        .collect();
    g.bench_function("crash3_6pt", |b| {
        b.iter(|| {
            for (s, &k) in cp.iter().zip(&scales) {
                let d = DEPTHS.map(|x| x * k);
                let prof = Profiles { depths1: &d, positions1: &POSITIONS, face1: Face::Front, depths2: &DEPTHS, positions2: &POSITIONS, face2: Face::Front };
                black_box(crash3::solve(black_box(s), &prof));
            }
        })
    });
    g.finish();
}

fn batch_driver(c: &mut Criterion) {
    let n = 1 << 20;
    let mp = momentum_pool();
    let cols: Vec<Vec<f64>> = (0..MomentumInput::LEN).map(|k| (0..n).map(|i| mp[i % POOL].to_array()[k]).collect()).collect();
    let col_refs: [Col; MomentumInput::LEN] = core::array::from_fn(|k| Col::per_sample(&cols[k]));
    let mut g = c.benchmark_group("batch");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(10);
    for threads in [1usize, 2] {
        // Fresh output vectors each call, as the Python API returns new arrays: this includes
        // the first-touch page faults of 21 × 8 MB, which are expensive on this VM.
        g.bench_function(format!("momentum_1M_{threads}threads"), |b| {
            b.iter(|| batch::install(Some(threads), || batch::run(n, momentum::kernel(&col_refs, RatioMode::FractionOfCritical))).unwrap())
        });
        // The same into reused buffers: the kernel and memory bandwidth without page faults.
        let mut out: Vec<Vec<f64>> = (0..21).map(|_| vec![0.0; n]).collect();
        let mut status = vec![0u8; n];
        g.bench_function(format!("momentum_1M_{threads}threads_reused_output"), |b| {
            b.iter(|| {
                let mut it = out.iter_mut();
                let cols: [&mut [f64]; 21] = core::array::from_fn(|_| it.next().map(|v| v.as_mut_slice()).unwrap_or_default());
                batch::install(Some(threads), || batch::run_into(cols, &mut status, momentum::kernel(&col_refs, RatioMode::FractionOfCritical))).unwrap()
            })
        });
    }
    g.finish();
}

fn mc_block(c: &mut Criterion) {
    let study = example_study(1 << 20);
    let mut g = c.benchmark_group("mc");
    g.throughput(Throughput::Elements(16384));
    g.bench_function("crash3_example_block_16384", |b| b.iter(|| black_box(batch::install(Some(1), || study.run(3..4)).unwrap())));
    // 16 blocks on 1 and 2 threads: the engine's scaling without Python in the loop.
    g.throughput(Throughput::Elements(16 * 16384));
    g.sample_size(10);
    for threads in [1usize, 2] {
        g.bench_function(format!("crash3_example_16_blocks_{threads}threads"), |b| {
            b.iter(|| black_box(batch::install(Some(threads), || study.run(0..16)).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, kernels, batch_driver, mc_block);
criterion_main!(benches);
