//! Tests of the tempered engine and the evaluation of evidence.

use super::state::STATE_MAGIC;
use super::*;
use crate::mc::rng::{fill_normals, LaneRng};
use crate::mc::{Dist, Model};
use crate::mc::{Prior, Sampler, TILE};
use crate::physics::momentum::{MomentumInput, MomentumOutput, RatioMode};
use crate::Status;

/// Momentum with v1 ~ N(13, 3), v2 ~ N(11, 3), vehicle 2's run-out distance and drag
/// uncertain; ΔV_1 observed as `dv1` ± `sd`, vehicle 2's run-out when `runout`.
pub(crate) fn problem(dv1: f64, sd: f64, runout: bool) -> Problem {
    let model = Model::Momentum(RatioMode::FractionOfCritical);
    let scalars = MomentumInput::NAMES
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
            "theta_n" => Dist::Const(0.3),
            "e" => Dist::Const(0.1),
            "ratio" => Dist::Const(1.0),
            "v1" => Dist::Normal { mean: 13.0, sd: 3.0 },
            "v2" => Dist::Normal { mean: 11.0, sd: 3.0 },
            _ => Dist::Const(0.0),
        })
        .collect();
    let mut ok = [false; Status::ALL.len()];
    ok[Status::Ok as usize] = true;
    let prior = Prior::new(model, scalars, vec![], vec![]).unwrap();
    let nrm = |mean: f64, sd: f64| Dist::Normal { mean, sd };
    let aux = Sampler::new(&["distance", "drag"], &[], vec![nrm(3.4, 0.3), nrm(0.7, 0.05)], vec![], vec![]).unwrap();
    let out = |n: &str| MomentumOutput::NAMES.iter().position(|x| *x == n).unwrap();
    let mut items = vec![Item::Observe { col: Column::Output(out("delta_v1")), value: dv1, sd }];
    if runout {
        let (vx, vy) = (out("v2x_after"), out("v2y_after"));
        items.push(Item::RunOut { vx, vy, distance: 0, drag: 1, direction: -0.6, direction_sd: 0.1, speed_sd: 0.5 });
    }
    Problem::new(prior, aux, items, ok).unwrap()
}

/// Tempers `smc` to β = 1 at an ESS fraction of 0.5, `moves` sweeps a stage.
fn temper(smc: &mut Smc, moves: usize) {
    while smc.beta < 1.0 {
        let beta = smc.next_beta(0.5);
        smc.reweight(beta);
        if beta < 1.0 {
            smc.resample();
            smc.moves(moves);
        }
    }
}

fn tempered(threads: usize) -> Smc {
    crate::batch::install(Some(threads), || {
        let mut smc = Smc::new(problem(6.5, 0.25, true), 2048, 8, 3).unwrap();
        temper(&mut smc, 3);
        smc
    })
    .unwrap()
}

/// The lane paths of the observations, bounds and run-outs (with and without a direction,
/// derived values written or not) give the bits of [`Problem::item`] sample by sample,
/// with unusable samples (non-finite outputs, a negative distance, zero or infinite drag
/// with zero distance) among them.
#[test]
fn lane_evaluation_is_the_sample_by_sample_evaluation() {
    let mut p = problem(6.5, 0.5, true);
    let out = |n: &str| MomentumOutput::NAMES.iter().position(|x| *x == n).unwrap();
    let v1 = MomentumInput::NAMES.iter().position(|x| *x == "v1").unwrap();
    let (vx, vy) = (out("v2x_after"), out("v2y_after"));
    p.items.extend([
        Item::Observe { col: Column::Input(v1), value: 14.0, sd: 2.0 },
        Item::Bounds { col: Column::Output(out("delta_v2")), lo: 3.0, hi: 9.0 },
        Item::RunOut { vx, vy, distance: 0, drag: 1, direction: f64::NAN, direction_sd: f64::NAN, speed_sd: 0.7 },
        Item::RunOut { vx, vy, distance: 0, drag: 1, direction: 3.1, direction_sd: 0.2, speed_sd: 0.4 },
    ]);
    let (d, m) = (p.dim(), 203); // a ragged tile
    let mut rng = LaneRng::new(5);
    let mut z = vec![0.0; (m * d).div_ceil(8) * 8];
    fill_normals(&mut rng, &mut z);
    let mut b = p.buffers();
    p.evaluate_tile(&z[..m * d], m, &mut b);
    // unusable samples: non-finite outputs and evidence inputs out of their domain
    let (ddv1, ddv2) = (out("delta_v1"), out("delta_v2"));
    for (i, (k, v)) in [(ddv1, f64::NAN), (vx, f64::INFINITY), (vy, f64::NAN), (ddv2, f64::NAN)].into_iter().enumerate() {
        b.sc.outputs[k * TILE + 3 * i] = v;
    }
    b.aux.inputs[20] = -1.0; // distance
    b.aux.inputs[TILE + 21] = 0.0; // drag
    (b.aux.inputs[22], b.aux.inputs[TILE + 22]) = (0.0, f64::INFINITY); // inf · 0
    for derived in [true, false] {
        b.slots.fill(f64::NAN);
        p.evaluate_items(m, &mut b, derived);
        for i in 0..m {
            let mut total = if p.accept[b.sc.status[i] as usize] { 0.0 } else { f64::NEG_INFINITY };
            for (k, item) in p.items.iter().enumerate() {
                let (l, r1, r2, x) = p.evidence().item(item, &b.sc, &b.aux, i, &mut (Vec::new(), Vec::new()));
                let got: Vec<u64> = (0..ITEM_SLOTS).map(|j| b.slots[(k * ITEM_SLOTS + j) * TILE + i].to_bits()).collect();
                let want = [l, r1, r2, x[0], x[1], x[2]];
                let used = if derived || !matches!(item, Item::RunOut { .. }) { 6 } else { 3 };
                let want: Vec<u64> = want.iter().enumerate().map(|(j, v)| if j < used { *v } else { f64::NAN }).map(f64::to_bits).collect();
                assert_eq!(got, want, "item {k}, sample {i}, derived {derived}");
                total += if l.is_nan() { f64::NEG_INFINITY } else { l };
            }
            assert_eq!(b.ll[i].to_bits(), total.to_bits(), "log L of sample {i}");
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_bits_on_any_thread_count() {
    let (a, b) = (tempered(1), tempered(2));
    assert!(a.stages > 1);
    assert_eq!(a.state_bytes(), b.state_bytes());
}

#[test]
fn a_sweep_split_over_calls_at_tile_boundaries_changes_no_bit() {
    let mut whole = Smc::new(problem(6.5, 0.25, true), 1024, 4, 5).unwrap();
    whole.reweight(0.3);
    let mut split = whole.clone();
    whole.moves(1);
    let sweep = split.begin_sweep();
    let (d, r) = (split.problem.dim(), split.problem.record_len());
    let mut mover = Mover::new(split.problem.clone());
    let at = 3 * TILE; // tiles 0-2 in one call, 3 in another
    let (z0, z1) = split.z.split_at_mut(at * d);
    let (r0, r1) = split.rec.split_at_mut(at * r);
    let accepted = mover.sweep(&sweep, 0, z0, r0).unwrap() + mover.sweep(&sweep, 3, z1, r1).unwrap();
    split.end_sweep(accepted);
    assert_eq!(whole.state_bytes(), split.state_bytes());
}

#[test]
fn a_restored_state_continues_bit_for_bit() {
    let mut a = Smc::new(problem(6.5, 0.25, false), 512, 4, 9).unwrap();
    a.reweight(0.2);
    a.resample();
    a.moves(1);
    let saved = a.state_bytes();
    a.moves(2);
    let mut b = Smc::new(problem(6.5, 0.25, false), 512, 4, 9).unwrap();
    b.restore(&saved).unwrap();
    b.moves(2);
    assert_eq!(a.state_bytes(), b.state_bytes());
    // another system's state, a damaged one, and a temperature outside [0, 1] are refused
    let mut other = Smc::new(problem(6.5, 0.25, false), 256, 4, 9).unwrap();
    assert!(other.restore(&saved).is_err());
    assert!(b.restore(&saved[..saved.len() - 1]).is_err());
    let mut bad = saved.clone();
    let beta_at = STATE_MAGIC.len() + 8 * 8;
    bad[beta_at..beta_at + 8].copy_from_slice(&2.0f64.to_le_bytes());
    assert!(b.restore(&bad).is_err());
    // and so are a negative scale and a schedule beyond the temperature
    let mut bad = saved.clone();
    bad[beta_at + 8..beta_at + 16].copy_from_slice(&(-1.0f64).to_le_bytes());
    assert!(b.restore(&bad).is_err());
    let mut run = Smc::new(problem(6.5, 0.25, false), 512, 4, 9).unwrap();
    let k = run.begin_stage(1 << 20);
    run.end_stage(&vec![0.5; k]);
    let staged = run.state_bytes();
    assert_eq!(run.schedule.betas.len(), 2);
    let mut fresh = Smc::new(problem(6.5, 0.25, false), 512, 4, 9).unwrap();
    fresh.restore(&staged).unwrap();
    assert_eq!((fresh.schedule.clone(), fresh.state_bytes()), (run.schedule.clone(), staged.clone()));
    let mut ahead = staged.clone();
    ahead[beta_at..beta_at + 8].copy_from_slice(&0.0f64.to_le_bytes()); // β below the schedule's last
    assert!(fresh.restore(&ahead).is_err());
}

#[test]
fn log_evidence_of_an_observed_input_matches_the_closed_form() {
    // v1 ~ N(13, 3) observed as 20 ± 0.5: Z = s/sqrt(3² + s²) exp(-½ (13 - 20)²/(3² + s²))
    let mut p = problem(0.0, 1.0, false);
    let v1 = MomentumInput::NAMES.iter().position(|x| *x == "v1").unwrap();
    p.items = vec![Item::Observe { col: Column::Input(v1), value: 20.0, sd: 0.5 }];
    let mut smc = Smc::new(p, 8192, 16, 2).unwrap();
    temper(&mut smc, 5);
    let s2: f64 = 9.0 + 0.25;
    let exact = (0.5 / s2.sqrt()).ln() - 0.5 * 49.0 / s2;
    let z: Vec<f64> = smc.log_z.clone();
    let mean = log_sum_exp(z.iter().copied()) - (z.len() as f64).ln();
    let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (z.len() - 1) as f64).sqrt() / (z.len() as f64).sqrt();
    assert!((mean - exact).abs() < 4.0 * sd + 0.02, "log Z {mean} ± {sd}, exact {exact}");
}

/// Proposals from a mixture fitted to the tempered cloud: the weighted mean of v1 is the
/// prior proposals' within their errors, far more of each proposal is effective, and any
/// split over threads and calls gives the same bits.
#[test]
fn fitted_proposals_agree_with_the_priors_and_are_efficient() {
    let p = problem(6.5, 0.5, true);
    let v1 = MomentumInput::NAMES.iter().position(|x| *x == "v1").unwrap();
    let mut smc = Smc::new(p.clone(), 4096, 8, 3).unwrap();
    temper(&mut smc, 5);
    let q = smc.fit_proposal().unwrap();
    let fitted = weighted::WeightedRun::new(p.clone(), vec![v1], 7, 100_000, 1000, 2048, 4000, weighted::Proposals::Fitted(q)).unwrap();
    let run = |threads: usize, splits: &[u64]| fitted.run_in_calls(threads, splits);
    let a = run(1, &[0, 100]);
    assert_eq!(a.to_bytes(), run(2, &[0, 7, 50, 100]).to_bytes());
    let prior = weighted::WeightedRun::new(p.clone(), vec![v1], 7, 1_000_000, 10_000, 2048, 4000, weighted::Proposals::Prior).unwrap();
    let b = prior.run(0..prior.n_blocks());
    let (fa, fb) = (a.ess() / a.n as f64, b.ess() / b.n as f64);
    assert!(fa > 0.5 && fa > 5.0 * fb, "effective fraction {fa} fitted against {fb} from the prior");
    let se = (a.std(0).powi(2) / a.ess() + b.std(0).powi(2) / b.ess()).sqrt();
    assert!((a.mean(0) - b.mean(0)).abs() < 4.0 * se, "{} against {} (se {se})", a.mean(0), b.mean(0));
    assert_eq!(a.saturated, 0);
    // the blocks weigh as the kept proposals do: with every proposal kept, the weight total is
    // the kept log weights' quantized exactly
    let q = smc.fit_proposal().unwrap();
    let all = weighted::WeightedRun::new(p.clone(), vec![v1], 7, 3000, 1000, 512, 3000, weighted::Proposals::Fitted(q)).unwrap();
    let acc = all.run(0..all.n_blocks());
    let total: u128 = all.kept_log_weights().iter().map(|&lw| u128::from(crate::stats::weighted::quantize(lw - all.ll_ref).0)).sum();
    assert_eq!(acc.total, total);
    assert!(all.kept_log_weights().iter().all(|&lw| lw <= all.ll_ref));
}
