//! Benchmark inputs shared by `kernels.rs` (criterion) and `profile.rs` (callgrind): fixed pools
//! of realistic samples and the illustrative crash3 Monte Carlo study.
#![allow(dead_code)]

use crashmc_core::kernel::ProfileCol;
use crashmc_core::mc::{Blocks, Dist, Model, PairMap, PairSpec, Prior, ProfileSpec, Study};
use crashmc_core::physics::crash3::{Crash3Input, ProfileCols};
use crashmc_core::physics::crush::Face;
use crashmc_core::physics::energy::EnergyInput;
use crashmc_core::physics::momentum::MomentumInput;
use crashmc_core::Status;

pub const POOL: usize = 1024;

fn lcg(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

pub fn momentum_pool() -> Vec<MomentumInput> {
    let mut s = 42u64;
    let mut r = |lo: f64, hi: f64| lo + (hi - lo) * lcg(&mut s);
    (0..POOL)
        .map(|_| MomentumInput {
            m1: r(800.0, 2500.0),
            m2: r(800.0, 2500.0),
            k1: r(1.0, 1.6),
            k2: r(1.0, 1.6),
            x1: r(-0.9, 0.9),
            y1: r(1.5, 2.3),
            x2: r(-0.9, 0.9),
            y2: r(1.5, 2.3),
            theta: r(-3.0, 3.0),
            v1: r(5.0, 30.0),
            v2: r(5.0, 30.0),
            omega1: 0.0,
            omega2: 0.0,
            theta_n: r(-1.0, 1.0),
            e: r(0.0, 0.3),
            ratio: 1.0,
        })
        .collect()
}

pub fn energy_pool() -> Vec<EnergyInput> {
    momentum_pool()
        .into_iter()
        .map(|m| EnergyInput {
            m1: m.m1,
            m2: m.m2,
            k1: m.k1,
            k2: m.k2,
            x1: m.x1,
            y1: m.y1,
            x2: m.x2,
            y2: m.y2,
            theta: m.theta,
            energy: 1e5 * m.v1 / 30.0,
            theta_e: m.theta_n,
            e: m.e,
            separation_vx: 0.5,
            separation_vy: -0.3,
            omega1: 0.0,
            omega2: 0.0,
            known_v1: f64::NAN,
            known_v2: f64::NAN,
        })
        .collect()
}

pub const DEPTHS: [f64; 6] = [0.05, 0.25, 0.40, 0.42, 0.30, 0.10];
pub const POSITIONS: [f64; 6] = [0.0, 0.34, 0.68, 1.02, 1.36, 1.70];

/// The illustrative crash3 study of `crashmc.mc.example` (about 20 uncertain inputs: masses,
/// radii, two correlated barrier lines, theta_e, theta, e, a yaw rate and 12 profile depths
/// with 2 common offsets), built directly on the core. Blocks of 16384 samples, as in every
/// `profile mc` and criterion figure of benches/README.md (`mc.run`'s default is 4096: the
/// per-sample work is the same, the serial pilot four times shorter).
pub fn example_study(n: u64) -> Study {
    let names = Crash3Input::NAMES;
    let c = Dist::Const;
    let nrm = |mean: f64, sd: f64| Dist::Normal { mean, sd };
    let scalars = names
        .iter()
        .map(|&name| match name {
            "m1" => nrm(1650.0, 40.0),
            "m2" => nrm(1420.0, 35.0),
            "k1" => nrm(1.35, 0.05),
            "k2" => nrm(1.28, 0.05),
            "width1" => c(1.80),
            "a1" => c(1.85),
            "b1" => c(2.70),
            "width2" => c(1.75),
            "a2" => c(1.75),
            "b2" => c(2.55),
            "theta_e" => nrm(0.40, 0.087),
            "theta" => nrm(-2.40, 0.05),
            "e" => Dist::truncated_normal(0.10, 0.05, 0.0, 0.3),
            "omega2" => Dist::Uniform { lo: -0.1, hi: 0.1 },
            "known_v1" | "known_v2" => c(f64::NAN), // both speeds unknown
            _ => c(0.0),                            // omega1, and A/B set by the pairs
        })
        .collect();
    let idx = |n: &str| names.iter().position(|x| *x == n).expect("a crash3 input");
    let barrier = |a: &str, b: &str, b1: f64| PairSpec {
        a: idx(a),
        b: idx(b),
        first: nrm(2.2, 0.3),
        second: nrm(b1, 2.5),
        rho: -0.3,
        map: PairMap::Barrier { mass: 1500.0, width: 1.7 },
    };
    let w = vec![0.0, 0.34, 0.68, 1.02, 1.36, 1.70];
    let depth = |mean: Vec<f64>| ProfileSpec { mean, sd: vec![0.03; 6], offset_sd: 0.02, clip_zero: true };
    let fixed = |mean: Vec<f64>| ProfileSpec { mean, sd: vec![0.0; 6], offset_sd: 0.0, clip_zero: false };
    let profiles =
        vec![depth(vec![0.12, 0.30, 0.42, 0.44, 0.33, 0.15]), fixed(w.clone()), depth(vec![0.20, 0.35, 0.38, 0.30, 0.18, 0.06]), fixed(w)];
    let model = Model::Crash3 { face1: Face::Front, face2: Face::Front };
    let out = model.output_names();
    let tracked = [
        "delta_v1",
        "delta_v2",
        "v1",
        "v2",
        "energy",
        "energy1",
        "energy2",
        "bes1",
        "bes2",
        "closing_speed_before",
        "omega1_after",
        "omega2_after",
    ]
    .iter()
    .filter_map(|n| out.iter().position(|o| o == n))
    .collect();
    let mut accept = [false; Status::ALL.len()];
    accept[Status::Ok as usize] = true;
    let prior = Prior::new(model, scalars, vec![barrier("A1", "B1", 22.0), barrier("A2", "B2", 24.0)], profiles).expect("a valid prior");
    Study::new(prior, Blocks::new(1, n, 16384).expect("blocks"), tracked, accept, accept, 8192).expect("a valid study")
}

/// The crash3 inputs of the benchmarks, from an energy-pool sample.
pub fn crash3_row(e: &EnergyInput) -> [f64; Crash3Input::LEN] {
    [
        e.m1,
        e.m2,
        e.k1,
        e.k2,
        1.8,
        1.9,
        2.6,
        1.75,
        1.7,
        2.4,
        5.2e4,
        1.1e6,
        4e4,
        8.5e5,
        0.25,
        -2.6 + 0.2 * e.theta_e,
        e.e,
        0.0,
        0.0,
        f64::NAN,
        f64::NAN,
    ]
}

/// Per-sample depths1 for `n` crash3 samples (DEPTHS scaled by 0.5 .. 1.5 over the pool).
pub fn crash3_depths(n: usize) -> Vec<f64> {
    (0..n).flat_map(|i| DEPTHS.map(|d| d * (0.5 + (i % POOL) as f64 / POOL as f64))).collect()
}

/// The benchmarks' crash3 profiles: `depths` (from [`crash3_depths`]) on vehicle 1, DEPTHS on
/// vehicle 2, both fronts at POSITIONS.
pub fn crash3_profiles(depths: &[f64], n: usize) -> ProfileCols<ProfileCol<'_>> {
    ProfileCols {
        depths1: ProfileCol::new(depths, n, 6),
        positions1: ProfileCol::Const(&POSITIONS),
        face1: Face::Front,
        depths2: ProfileCol::Const(&DEPTHS),
        positions2: ProfileCol::Const(&POSITIONS),
        face2: Face::Front,
    }
}
