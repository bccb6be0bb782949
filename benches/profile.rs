//! A fixed workload for instruction counting, which is repeatable on this noisy machine where
//! wall-clock timings are not:
//!
//!     cargo build --release --example profile
//!     valgrind --tool=callgrind target/release/examples/profile momentum 200000
//!     callgrind_annotate callgrind.out.<pid> | head -30
//!
//! Kernels: momentum, energy, crash3 (batch driver, one thread) and mc (the illustrative crash3
//! study). Prints a checksum so that the work cannot be optimized away.

use crashmc_core::batch::{self, Col};
use crashmc_core::crash3::{self, Crash3Input};
use crashmc_core::energy::{self, Contact, EnergyInput};
use crashmc_core::momentum::{self, MomentumInput, RatioMode};

#[path = "inputs.rs"]
mod inputs;
use inputs::{crash3_depths, crash3_profiles, crash3_row, energy_pool, example_study, momentum_pool};

fn columns<const N: usize>(rows: &[[f64; N]], n: usize) -> Vec<Vec<f64>> {
    (0..N).map(|k| (0..n).map(|i| rows[i % rows.len()][k]).collect()).collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kernel = args.get(1).map_or("momentum", String::as_str);
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200_000);
    let checksum = batch::install(Some(1), || match kernel {
        "momentum" => {
            let rows: Vec<_> = momentum_pool().iter().map(MomentumInput::to_array).collect();
            let cols = columns(&rows, n);
            let c: [Col; MomentumInput::LEN] = core::array::from_fn(|k| Col::per_sample(&cols[k]));
            batch::run(n, momentum::kernel(&c, RatioMode::FractionOfCritical)).columns[6].iter().filter(|v| v.is_finite()).sum::<f64>()
        }
        "energy" => {
            let rows: Vec<_> = energy_pool().iter().map(EnergyInput::to_array).collect();
            let cols = columns(&rows, n);
            let c: [Col; EnergyInput::LEN] = core::array::from_fn(|k| Col::per_sample(&cols[k]));
            batch::run(n, energy::kernel(&c, Contact::Pinned)).columns[8].iter().sum::<f64>()
        }
        "crash3" => {
            let rows: Vec<_> = energy_pool().iter().map(crash3_row).collect();
            let cols = columns(&rows, n);
            let c: [Col; Crash3Input::LEN] = core::array::from_fn(|k| Col::per_sample(&cols[k]));
            let depths = crash3_depths(n);
            let prof = crash3_profiles(&depths, n);
            batch::run(n, crash3::kernel(&c, &prof)).columns[12].iter().sum::<f64>()
        }
        "mc" => {
            let study = example_study(n as u64);
            let acc = study.run(0..study.n_blocks());
            acc.mean(0)
        }
        other => panic!("unknown kernel {other}: momentum, energy, crash3 or mc"),
    })
    .expect("a thread pool");
    println!("{kernel} {n}: checksum {checksum}");
}
