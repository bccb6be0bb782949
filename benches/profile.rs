//! A fixed workload for instruction counting, which is repeatable on this noisy machine where
//! wall-clock timings are not:
//!
//!     cargo build --release --example profile
//!     valgrind --tool=callgrind target/release/examples/profile momentum 200000
//!     callgrind_annotate callgrind.out.<pid> | head -30
//!
//! Kernels: momentum, energy, crash3 (batch driver, one thread) and mc (the illustrative crash3
//! study). Prints a checksum so that the work cannot be optimized away.

use crashmc_core::batch::{self, Col, ProfileCol};
use crashmc_core::crash3::{self, Crash3Input, ProfileCols};
use crashmc_core::crush::Face;
use crashmc_core::energy::{self, Contact, EnergyInput};
use crashmc_core::momentum::{self, MomentumInput, RatioMode};

#[path = "inputs.rs"]
mod inputs;
use inputs::{energy_pool, example_study, momentum_pool, DEPTHS, POOL, POSITIONS};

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
            let rows: Vec<_> = energy_pool()
                .iter()
                .map(|e| [e.m1, e.m2, e.k1, e.k2, 1.8, 1.9, 2.6, 1.75, 1.7, 2.4, 5.2e4, 1.1e6, 4e4, 8.5e5, 0.25, -2.6 + 0.2 * e.theta_e, e.e, 0.0, 0.0])
                .collect();
            let cols = columns(&rows, n);
            let c: [Col; Crash3Input::LEN] = core::array::from_fn(|k| Col::per_sample(&cols[k]));
            let depths: Vec<f64> = (0..n).flat_map(|i| DEPTHS.map(|d| d * (0.5 + (i % POOL) as f64 / POOL as f64))).collect();
            let prof = ProfileCols {
                depths1: ProfileCol::new(&depths, n, 6),
                positions1: ProfileCol::Const(&POSITIONS),
                face1: Face::Front,
                depths2: ProfileCol::Const(&DEPTHS),
                positions2: ProfileCol::Const(&POSITIONS),
                face2: Face::Front,
            };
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
