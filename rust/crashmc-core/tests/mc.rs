//! The Monte Carlo engine's guarantees, without Python.

use crashmc_core::batch;
use crashmc_core::mc::{Blocks, Dist, Model, PairMap, PairSpec, Prior, ProfileSpec, Study};
use crashmc_core::physics::crash3::Crash3Input;
use crashmc_core::physics::crush::Face;
use crashmc_core::Status;

fn accept_ok() -> [bool; Status::ALL.len()] {
    let mut a = [false; Status::ALL.len()];
    a[Status::Ok as usize] = true;
    a
}

fn study(n: u64, sd_scale: f64) -> Study {
    let names = Crash3Input::NAMES;
    let c = |v: f64| Dist::Const(v);
    let nrm = |m: f64, s: f64| if sd_scale == 0.0 { Dist::Const(m) } else { Dist::Normal { mean: m, sd: s * sd_scale } };
    let mut scalars = vec![];
    for name in names {
        scalars.push(match name {
            "m1" => nrm(1800.0, 40.0),
            "m2" => nrm(1450.0, 30.0),
            "k1" => c(1.35),
            "k2" => c(1.25),
            "width1" => c(1.8),
            "a1" => c(1.9),
            "b1" => c(2.6),
            "width2" => c(1.75),
            "a2" => c(1.7),
            "b2" => c(2.4),
            "A1" | "B1" | "A2" | "B2" => c(0.0), // set by the pairs
            "theta_e" => nrm(0.25, 0.08),
            "theta" => nrm(-2.6, 0.05),
            "e" => c(0.1),
            "known_v1" | "known_v2" => c(f64::NAN),
            _ => c(0.0),
        });
    }
    let idx = |n: &str| names.iter().position(|x| *x == n).unwrap();
    let pairs = vec![
        PairSpec { a: idx("A1"), b: idx("B1"), first: nrm(5.2e4, 4e3), second: nrm(1.1e6, 8e4), rho: 0.8, map: PairMap::Identity },
        PairSpec {
            a: idx("A2"),
            b: idx("B2"),
            first: nrm(1.8, 0.1),
            second: nrm(28.0, 2.0),
            rho: -0.3,
            map: PairMap::Barrier { mass: 1500.0, width: 1.7 },
        },
    ];
    let d = vec![0.05, 0.25, 0.40, 0.42, 0.30, 0.10];
    let w = vec![0.0, 0.34, 0.68, 1.02, 1.36, 1.70];
    let profiles = vec![
        ProfileSpec { mean: d.clone(), sd: vec![0.02 * sd_scale; 6], offset_sd: 0.01 * sd_scale, clip_zero: true },
        ProfileSpec { mean: w.clone(), sd: vec![0.0; 6], offset_sd: 0.0, clip_zero: false },
        ProfileSpec { mean: d, sd: vec![0.02 * sd_scale; 6], offset_sd: 0.0, clip_zero: true },
        ProfileSpec { mean: w, sd: vec![0.0; 6], offset_sd: 0.0, clip_zero: false },
    ];
    let model = Model::Crash3 { face1: Face::Front, face2: Face::Front };
    let out = model.output_names();
    let tracked = ["delta_v1", "delta_v2", "v1", "v2", "energy", "bes1"].iter().map(|n| out.iter().position(|o| o == n).unwrap()).collect();
    Study::new(
        Prior::new(model, scalars, pairs, profiles).unwrap(),
        Blocks::new(2026, n, 4096).unwrap(),
        tracked,
        accept_ok(),
        accept_ok(),
        4096,
    )
    .unwrap()
}

#[test]
fn results_are_bit_identical_for_any_threads_and_chunking() {
    let s = study(100_000, 1.0);
    let nb = s.n_blocks();
    let one = batch::install(Some(1), || s.run(0..nb)).unwrap();
    let two = batch::install(Some(2), || s.run(0..nb)).unwrap();
    let mut chunked = batch::install(Some(3), || s.run(0..7)).unwrap();
    chunked.merge(&s.run(7..8)).unwrap();
    chunked.merge(&s.run(8..nb)).unwrap();
    assert_eq!(one.to_bytes(), two.to_bytes());
    assert_eq!(one.to_bytes(), chunked.to_bytes());
    assert_eq!(one.n, 100_000);
    assert_eq!(one.status_counts.iter().sum::<u64>(), 100_000);
    for k in 0..6 {
        assert_eq!(one.mean(k).to_bits(), chunked.mean(k).to_bits());
        assert!(one.std(k) > 0.0);
        let (q05, q50, q95) = (one.quantile(k, 0.05), one.quantile(k, 0.5), one.quantile(k, 0.95));
        assert!(q05 < q50 && q50 < q95, "{k}: {q05} {q50} {q95}");
    }
    let back = crashmc_core::mc::Accumulator::from_bytes(&one.to_bytes()).unwrap();
    assert_eq!(back, one);
}

#[test]
fn samples_are_the_draws_of_the_run() {
    let s = study(10_000, 1.0);
    let raw = s.samples(5000);
    let ok = raw.status.iter().filter(|&&c| c == 0).count() as u64;
    let acc = s.run(0..2); // blocks 0 and 1 hold samples 0..8192
    let first = s.run(0..1);
    assert!(first.status_counts[0] <= acc.status_counts[0]);
    let raw_block0 = s.samples(4096);
    assert_eq!(raw_block0.status.iter().filter(|&&c| c == 0).count() as u64, first.status_counts[0]);
    assert!(ok > 4000);
}

#[test]
fn zero_variance_study_equals_the_deterministic_solve() {
    let s = study(20_000, 0.0);
    let acc = s.run(0..s.n_blocks());
    let raw = s.samples(1);
    let out_names = s.prior.model.output_names();
    for (j, &t) in s.tracked.iter().enumerate() {
        let v = raw.outputs[t][0];
        assert_eq!(acc.mean(j), v, "{}", out_names[t]);
        assert_eq!(acc.std(j), 0.0);
        assert_eq!(acc.quantile(j, 0.5), v);
        assert_eq!(acc.outputs[j].min, v);
    }
}

#[test]
fn an_empty_randomly_offset_profile_is_invalid_samples_not_a_panic() {
    // Python refuses such a profile; the core must still not panic on one.
    let s = study(3000, 1.0);
    let mut profiles = s.prior.sampler.profiles.clone();
    profiles[0] = ProfileSpec { mean: vec![], sd: vec![], offset_sd: 0.1, clip_zero: true };
    let prior = Prior::new(s.prior.model, s.prior.sampler.scalars.clone(), s.prior.sampler.pairs.clone(), profiles).unwrap();
    let empty = Study::new(prior, s.blocks, s.tracked.clone(), s.accept, s.accept_speeds, s.bins).unwrap();
    let acc = empty.run(0..empty.n_blocks());
    assert_eq!(acc.n, 3000);
    assert_eq!(acc.status_counts[Status::InvalidInput as usize], 3000);
    assert!(empty.samples(10).outputs.iter().all(|c| c.iter().all(|v| v.is_nan())));
}
