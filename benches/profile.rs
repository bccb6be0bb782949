//! A fixed workload for instruction counting, which is repeatable on this noisy machine where
//! wall-clock timings are not:
//!
//!     cargo build --release --example profile
//!     valgrind --tool=callgrind target/release/examples/profile momentum 200000
//!     callgrind_annotate callgrind.out.<pid> | head -30
//!
//! Kernels: momentum, energy, crash3 (batch driver, one thread), mc (the illustrative crash3
//! study), normals (the random-number generator's standard normals), accum (its statistics), waccum
//! (the weighted engine's statistics), infer (Metropolis sweeps of a reconstruction's
//! particles), weighted (the weighted engine on the same model with weak evidence) and forward
//! (the forward engine on its study).
//! Prints a checksum so that the work cannot be optimized away.

use crashmc_core::batch;
use crashmc_core::infer::weighted::{Proposals, WeightedRun};
use crashmc_core::infer::{Column, Item, Problem, Smc};
use crashmc_core::kernel::status::Status;
use crashmc_core::kernel::Col;
use crashmc_core::mc::rng::{self, LaneRng};
use crashmc_core::mc::{Blocks, Dist, Model, Prior, Sampler, Study};
use crashmc_core::physics::crash3::{self, Crash3Input};
use crashmc_core::physics::energy::{self, Contact, EnergyInput};
use crashmc_core::physics::momentum::{self, MomentumInput, MomentumOutput, RatioMode};
use crashmc_core::stats::accum::{Accumulator, BlockSums};
use crashmc_core::stats::weighted::{quantize_all, WeightedAccumulator, WeightedBlockSums};

#[path = "inputs.rs"]
mod inputs;
use inputs::{crash3_depths, crash3_profiles, crash3_row, energy_pool, example_study, momentum_pool};

fn columns<const N: usize>(rows: &[[f64; N]], n: usize) -> Vec<Vec<f64>> {
    (0..N).map(|k| (0..n).map(|i| rows[i % rows.len()][k]).collect()).collect()
}

/// The momentum outputs `mc.run` follows by default (python/crashmc/mc/plan.py), as indices.
fn default_outputs() -> Vec<usize> {
    let names = [
        "delta_v1",
        "delta_v2",
        "energy_loss",
        "pdof_x",
        "v1x_after",
        "v1y_after",
        "v2x_after",
        "v2y_after",
        "omega1_after",
        "omega2_after",
    ];
    names.iter().map(|o| MomentumOutput::NAMES.iter().position(|x| x == o).expect("an output")).collect()
}

/// The momentum reconstruction of benches/bench_infer.py (v1, v2, theta_n and vehicle 2's
/// run-out distance and drag uncertain; ΔV_1 observed, vehicle 2's run-out) at β = 1.
fn infer_problem(particles: usize) -> Smc {
    let model = Model::Momentum(RatioMode::FractionOfCritical);
    let names = MomentumInput::NAMES;
    let nrm = |mean: f64, sd: f64| Dist::Normal { mean, sd };
    let scalars = names
        .iter()
        .map(|&name| match name {
            "m1" => Dist::Const(1500.0),
            "m2" => Dist::Const(1400.0),
            "k1" => Dist::Const(1.3),
            "k2" => Dist::Const(1.25),
            "x1" => Dist::Const(0.3),
            "y1" | "y2" => Dist::Const(1.9),
            "x2" => Dist::Const(-0.2),
            "theta" => Dist::Const(-2.4),
            "e" => Dist::Const(0.1),
            "ratio" => Dist::Const(1.0),
            "v1" => nrm(13.0, 3.0),
            "v2" => nrm(11.0, 3.0),
            "theta_n" => nrm(0.3, 0.1),
            _ => Dist::Const(0.0),
        })
        .collect();
    let ok = {
        let mut a = [false; Status::ALL.len()];
        a[Status::Ok as usize] = true;
        a
    };
    let prior = Prior::new(model, scalars, vec![], vec![]).expect("a prior");
    let aux = Sampler::new(&["distance", "drag"], &[], vec![nrm(3.4, 0.3), nrm(0.7, 0.05)], vec![], vec![]).expect("a sampler");
    let out = |n: &str| MomentumOutput::NAMES.iter().position(|x| *x == n).expect("an output");
    let items = vec![
        Item::Observe { col: Column::Output(out("delta_v1")), value: 6.6, sd: 0.25 },
        Item::RunOut {
            vx: out("v2x_after"),
            vy: out("v2y_after"),
            distance: 0,
            drag: 1,
            direction: -0.6,
            direction_sd: 0.05,
            speed_sd: 0.3,
        },
    ];
    let mut smc = Smc::new(Problem::new(prior, aux, items, ok).expect("a problem"), particles, 16, 7).expect("particles");
    smc.reweight(1.0);
    smc
}

/// The record columns infer.run follows for bench_infer.py's problem: the uncertain inputs,
/// the reconstruction's outputs and those the run-out reads.
fn followed_columns(problem: &Problem) -> Vec<usize> {
    let ni = problem.n_inputs();
    let mut columns: Vec<usize> =
        ["v1", "v2", "theta_n"].iter().map(|v| MomentumInput::NAMES.iter().position(|x| x == v).expect("an input")).collect();
    let followed = ["delta_v1", "delta_v2", "energy_loss", "pdof_x", "v2x_after", "v2y_after"];
    columns.extend(followed.iter().map(|o| ni + MomentumOutput::NAMES.iter().position(|x| x == o).expect("an output")));
    columns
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
            // the random-number generator's standard normals alone, a tile-sized buffer refilled
            let mut rng = LaneRng::new(1);
            let mut z = vec![0.0; 128];
            let mut sum = 0.0;
            for _ in 0..n.div_ceil(z.len()) {
                rng::fill_normals(&mut rng, &mut z);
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
                    rng::fill_normals(&mut rng, &mut z); // fresh values now and then
                }
                for (c, col) in z.chunks_exact(tile).enumerate() {
                    acc.push_tile(c, col, &accepted, &mut sums);
                }
            }
            acc.end_block(&mut sums);
            acc.mean(0)
        }
        "waccum" => {
            // the weighted engine's statistics alone, as "accum" with weights
            let (k, tile) = (12, 128);
            let mut rng = LaneRng::new(2);
            let mut z = vec![0.0; k * tile];
            let mut acc = WeightedAccumulator::new(vec![0.0; k], vec![(-4.0, 4.0); k], 8192);
            let mut sums = WeightedBlockSums::new(k);
            let (mut wq, mut wf) = (vec![0; tile], vec![0.0; tile]);
            let log_w: Vec<f64> = (0..tile).map(|i| -0.01 * i as f64).collect();
            quantize_all(&log_w, 0.0, &mut wq, &mut wf);
            for t in 0..n.div_ceil(tile) {
                if t % 64 == 0 {
                    rng::fill_normals(&mut rng, &mut z);
                }
                acc.push_weights(&wq, &wf, 0, &mut sums);
                for (c, col) in z.chunks_exact(tile).enumerate() {
                    acc.push_column(c, col, &wq, &wf, &mut sums);
                }
            }
            acc.end_block(&mut sums);
            acc.mean(0)
        }
        "weighted" => {
            // the weighted engine on infer's problem with bench_infer.py's weak evidence (ΔV_1
            // ± 1 m/s, vehicle 2's run-out speed ± 1.5 m/s), following v1, v2, theta_n
            let mut problem = infer_problem(256).problem;
            for item in problem.items.iter_mut() {
                match item {
                    Item::Observe { sd, .. } => *sd = 1.0,
                    Item::RunOut { direction, speed_sd, .. } => (*direction, *speed_sd) = (f64::NAN, 1.5),
                    _ => {}
                }
            }
            let columns = followed_columns(&problem);
            let s = WeightedRun::new(problem, columns, 7, n as u64, 4096, 8192, 256, Proposals::Prior).expect("a weighted run");
            let acc = s.run(0..s.n_blocks());
            acc.mean(0)
        }
        "fitted" => {
            // the weighted engine with proposals from a mixture fitted to the tight evidence's
            // particles at β = 1 (the "infer" workload's), following the weighted workload's
            // columns
            let smc = infer_problem(16384);
            let q = smc.fit_proposal().expect("a fit");
            let columns = followed_columns(&smc.problem);
            let s = WeightedRun::new(smc.problem, columns, 7, n as u64, 4096, 8192, 256, Proposals::Fitted(q)).expect("a fitted run");
            let acc = s.run(0..s.n_blocks());
            acc.mean(0)
        }
        "forward" => {
            // the forward engine on the weighted workload's prior and outputs: what the weighted engine is
            // measured against
            let p = infer_problem(256).problem;
            let tracked = default_outputs();
            let blocks = Blocks::new(7, n as u64, 4096).expect("blocks");
            let study = Study::new(p.prior.clone(), blocks, tracked, p.accept, p.accept, 8192).expect("a study");
            study.run(0..study.n_blocks()).mean(0)
        }
        "infer" => {
            // bench_infer.py's tight-evidence momentum reconstruction: Metropolis sweeps of
            // 16384 particles at β = 1, n / 16384 of them
            let mut smc = infer_problem(16384);
            let sweeps = n.div_ceil(16384).max(1);
            smc.moves(sweeps);
            smc.ll(0) + smc.ll(16383)
        }
        other => panic!("unknown kernel {other}: momentum, energy, crash3, mc, normals, accum, waccum, infer, weighted, fitted or forward"),
    })
    .expect("a thread pool");
    println!("{kernel} {n}: checksum {checksum}");
}
