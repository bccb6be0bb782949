//! criterion benchmarks of the per-sample kernels and the batch driver (cargo bench).
//!
//! Run: `cargo bench --bench kernels` (from the repository root). Each kernel is timed on a
//! fixed pool of realistic samples so that branch prediction sees real variety: `kernel/*` the
//! scalar solve, `lanes/*` the 8-lane batch kernels on each instruction set, `batch/*` the
//! parallel driver, `mc/*` blocks of the illustrative crash3 study.

use std::hint::black_box;

use crashmc_core::batch;
use crashmc_core::kernel::Col;
use crashmc_core::physics::crash3::{self, Crash3Input, Profiles};
use crashmc_core::physics::crush::{self, Face};
use crashmc_core::physics::energy::{self, Contact, EnergyInput, EnergyOutput};
use crashmc_core::physics::momentum::{self, MomentumInput, MomentumOutput, RatioMode};
use crashmc_core::simd::Isa;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

#[path = "inputs.rs"]
mod inputs;
use inputs::{crash3_depths, crash3_profiles, crash3_row, energy_pool, example_study, momentum_pool, DEPTHS, POOL, POSITIONS};

fn kernels(c: &mut Criterion) {
    let mut g = c.benchmark_group("kernel");
    g.throughput(Throughput::Elements(POOL as u64));
    let mp = momentum_pool();
    g.bench_function("momentum", |b| {
        b.iter(|| {
            for s in &mp {
                black_box(momentum::solve(black_box(s), RatioMode::FractionOfCritical));
            }
        })
    });
    let ep = energy_pool();
    g.bench_function("energy_pinned", |b| {
        b.iter(|| {
            for s in &ep {
                black_box(energy::solve(black_box(s), Contact::Pinned));
            }
        })
    });
    g.bench_function("energy_sideswipe", |b| {
        b.iter(|| {
            for s in &ep {
                black_box(energy::solve(black_box(s), Contact::Sideswipe));
            }
        })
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
    let cp: Vec<Crash3Input> = ep.iter().map(|e| Crash3Input::from_array(&crash3_row(e))).collect();
    g.bench_function("crash3_6pt", |b| {
        b.iter(|| {
            for (s, &k) in cp.iter().zip(&scales) {
                let d = DEPTHS.map(|x| x * k);
                let prof = Profiles {
                    depths1: &d,
                    positions1: &POSITIONS,
                    face1: Face::Front,
                    depths2: &DEPTHS,
                    positions2: &POSITIONS,
                    face2: Face::Front,
                };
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
                batch::install(Some(threads), || {
                    batch::run_into(cols, &mut status, momentum::kernel(&col_refs, RatioMode::FractionOfCritical))
                })
                .unwrap()
            })
        });
        // Reused and 64-byte aligned (as the Python binding's large columns): 168 MB of
        // outputs, written with non-temporal stores.
        let mut aligned: Vec<Vec<f64>> = (0..21).map(|_| vec![0.0; n + 8]).collect();
        g.bench_function(format!("momentum_1M_{threads}threads_reused_aligned_output"), |b| {
            b.iter(|| {
                let mut it = aligned.iter_mut();
                let cols: [&mut [f64]; 21] = core::array::from_fn(|_| {
                    let v = it.next().unwrap();
                    let at = v.as_ptr().align_offset(64);
                    &mut v[at..at + n]
                });
                batch::install(Some(threads), || {
                    batch::run_into(cols, &mut status, momentum::kernel(&col_refs, RatioMode::FractionOfCritical))
                })
                .unwrap()
            })
        });
    }
    g.finish();
}

/// One thread, 64 Ki samples into reused buffers (cache-resident inputs), per instruction set:
/// what the 8-lane kernels gain over the scalar solve of `kernel/*` and across AVX-512, AVX2
/// and the x86-64 baseline (the same bits on each).
fn lanes(c: &mut Criterion) {
    let n = 1 << 16;
    let mp = momentum_pool();
    let ep = energy_pool();
    let mcols: Vec<Vec<f64>> = (0..MomentumInput::LEN).map(|k| (0..n).map(|i| mp[i % POOL].to_array()[k]).collect()).collect();
    let ecols: Vec<Vec<f64>> = (0..EnergyInput::LEN).map(|k| (0..n).map(|i| ep[i % POOL].to_array()[k]).collect()).collect();
    let ccols: Vec<Vec<f64>> = (0..Crash3Input::LEN).map(|k| (0..n).map(|i| crash3_row(&ep[i % POOL])[k]).collect()).collect();
    let depths = crash3_depths(n);
    let mrefs: [Col; MomentumInput::LEN] = core::array::from_fn(|k| Col::per_sample(&mcols[k]));
    let erefs: [Col; EnergyInput::LEN] = core::array::from_fn(|k| Col::per_sample(&ecols[k]));
    let crefs: [Col; Crash3Input::LEN] = core::array::from_fn(|k| Col::per_sample(&ccols[k]));
    let prof = crash3_profiles(&depths, n);
    let mut out: Vec<Vec<f64>> = (0..crash3::OUTPUT_LEN).map(|_| vec![0.0; n]).collect();
    let mut status = vec![0u8; n];
    let mut g = c.benchmark_group("lanes");
    g.throughput(Throughput::Elements(n as u64));
    for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
        macro_rules! case {
            ($name:literal, $o:expr, $kernel:expr) => {
                g.bench_function(format!("{}_{}", $name, isa.name()), |b| {
                    b.iter(|| {
                        let mut it = out.iter_mut();
                        let cols: [&mut [f64]; $o] = core::array::from_fn(|_| it.next().map(|v| v.as_mut_slice()).unwrap_or_default());
                        batch::install(Some(1), || batch::run_isa_into(isa, cols, &mut status, &$kernel)).unwrap()
                    })
                });
            };
        }
        case!("momentum", MomentumOutput::LEN, momentum::kernel(&mrefs, RatioMode::FractionOfCritical));
        case!("energy", EnergyOutput::LEN, energy::kernel(&erefs, Contact::Pinned));
        case!("crash3", crash3::OUTPUT_LEN, crash3::kernel(&crefs, &prof));
    }
    g.finish();
}

fn mc_block(c: &mut Criterion) {
    let study = example_study(1 << 20);
    let mut g = c.benchmark_group("mc");
    g.throughput(Throughput::Elements(16384));
    g.bench_function("crash3_example_block_16384", |b| b.iter(|| black_box(batch::install(Some(1), || study.run(3..4)).unwrap())));
    // 16 blocks on 1 and 2 threads: the engine's scaling without Python in the loop (blocks
    // 1..17: block 0's statistics come from the pilot, so a run over it solves one block less).
    g.throughput(Throughput::Elements(16 * 16384));
    g.sample_size(10);
    for threads in [1usize, 2] {
        g.bench_function(format!("crash3_example_16_blocks_{threads}threads"), |b| {
            b.iter(|| black_box(batch::install(Some(threads), || study.run(1..17)).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, kernels, lanes, batch_driver, mc_block);
criterion_main!(benches);
