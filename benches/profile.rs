//! A fixed workload for instruction counting, which is repeatable on this noisy machine where
//! wall-clock timings are not:
//!
//!     cargo build --release --example profile
//!     valgrind --tool=callgrind target/release/examples/profile momentum 200000
//!     callgrind_annotate callgrind.out.<pid> | head -30
//!
//! Kernels: momentum, energy, crash3 (batch driver, one thread), mc (the illustrative crash3
//! study), normals (the Monte Carlo stream's standard normals) and accum (its statistics).
//! Prints a checksum so that the work cannot be optimized away.

use crashmc_core::batch::{self, Col};
use crashmc_core::crash3::{self, Crash3Input};
use crashmc_core::energy::{self, Contact, EnergyInput};
use crashmc_core::mc::accum::{Accumulator, BlockSums};
use crashmc_core::mc::stream::{self, LaneRng};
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
        "normals" => {
            // the Monte Carlo stream's standard normals alone, a tile-sized buffer refilled
            let mut rng = LaneRng::new(1);
            let mut z = vec![0.0; 128];
            let mut sum = 0.0;
            for _ in 0..n.div_ceil(z.len()) {
                stream::fill_normals(&mut rng, &mut z);
                sum += z[0] + z[127]; // a serial sum of all 128 would cost more than drawing them
            }
            sum
        }
        "accum" => {
            // the Monte Carlo statistics alone: 12 outputs of normal values, a tile at a time
            let (k, tile) = (12, 128);
            let mut rng = LaneRng::new(2);
            let mut z = vec![0.0; k * tile];
            let mut acc = Accumulator::new(vec![0.0; k], vec![(-4.0, 4.0); k], 8192);
            let mut sums = BlockSums::new(k);
            let accepted = vec![true; tile];
            for t in 0..n.div_ceil(tile) {
                if t % 64 == 0 {
                    stream::fill_normals(&mut rng, &mut z); // fresh values now and then
                }
                for (c, col) in z.chunks_exact(tile).enumerate() {
                    acc.push_tile(c, col, &accepted, &mut sums);
                }
            }
            acc.end_block(&mut sums);
            acc.mean(0)
        }
        other => panic!("unknown kernel {other}: momentum, energy, crash3, mc, normals or accum"),
    })
    .expect("a thread pool");
    println!("{kernel} {n}: checksum {checksum}");
}
