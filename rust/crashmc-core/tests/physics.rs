//! cargo tests of the core without Python: the published tables (docs/model.md §11), conservation
//! laws (§2), the §5 agreement of the two methods, crush integrals (§6) and the batch driver.

use crashmc_core::batch;
use crashmc_core::kernel::Col;
use crashmc_core::physics::crash3::{self, Crash3Crush, Crash3Input, Profiles};
use crashmc_core::physics::crush::{self, Face};
use crashmc_core::physics::energy::{self, Contact, EnergyInput};
use crashmc_core::physics::momentum::{self, MomentumInput, MomentumOutput, RatioMode};
use crashmc_core::physics::nondim::{self, NondimInput};
use crashmc_core::Status;
use serde_json::Value;

const LB: f64 = 0.45359237;
const FT: f64 = 0.3048;
const IN: f64 = 0.0254;
const MPH: f64 = 0.44704;
const DEG: f64 = std::f64::consts::PI / 180.0;
const LBF_FT: f64 = 4.4482216152605 * 0.3048;

fn cases() -> Vec<Value> {
    let text = include_str!("../../../tests/data/published_cases.json");
    let v: Value = serde_json::from_str(text).unwrap();
    v["cases"].as_array().unwrap().clone()
}

fn get(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("missing {k}"))
}

/// The published tolerance: 0.1 % relative, 0.02 absolute near zero.
fn assert_published(name: &str, got: f64, published: f64) {
    let tol = (1e-3 * published.abs()).max(0.02);
    assert!((got - published).abs() <= tol, "{name}: got {got}, published {published}");
}

fn geometry(i: &Value) -> [f64; 9] {
    [
        get(i, "W1_lb") * LB,
        get(i, "W2_lb") * LB,
        get(i, "k1_ft") * FT,
        get(i, "k2_ft") * FT,
        get(i, "x1_in") * IN,
        get(i, "y1_in") * IN,
        get(i, "x2_in") * IN,
        get(i, "y2_in") * IN,
        get(i, "theta_deg") * DEG,
    ]
}

fn check_outputs(id: &str, outputs: &Value, lookup: impl Fn(&str) -> f64) {
    let map: &[(&str, &str, f64)] = &[
        ("V1x_mph", "v1x_after", MPH),
        ("V1y_mph", "v1y_after", MPH),
        ("V2x_mph", "v2x_after", MPH),
        ("V2y_mph", "v2y_after", MPH),
        ("w1_degps", "omega1_after", DEG),
        ("w2_degps", "omega2_after", DEG),
        ("dV1_mph", "delta_v1", MPH),
        ("dV2_mph", "delta_v2", MPH),
        ("energy_loss_lbfft", "energy_loss", LBF_FT),
        ("pdof_x_deg", "pdof_x", DEG),
        ("s_before_mph", "closing_speed_before", MPH),
        ("CVx_mph", "closing_vx", MPH),
        ("CVy_mph", "closing_vy", MPH),
        ("v1_mph", "v1", MPH),
        ("v2_mph", "v2", MPH),
    ];
    for (key, val) in outputs.as_object().unwrap() {
        let (_, field, unit) = map.iter().find(|m| m.0 == key).unwrap_or_else(|| panic!("unmapped {key}"));
        assert_published(&format!("{id} {key}"), lookup(field) / unit, val.as_f64().unwrap());
    }
}

#[test]
fn published_cases_match() {
    let mut checked = 0;
    for case in cases() {
        let i = &case["inputs"];
        let g = geometry(i);
        let id = case["id"].as_str().unwrap();
        if case["method"] == "momentum" {
            let inp = MomentumInput {
                m1: g[0],
                m2: g[1],
                k1: g[2],
                k2: g[3],
                x1: g[4],
                y1: g[5],
                x2: g[6],
                y2: g[7],
                theta: g[8],
                v1: get(i, "v1_mph") * MPH,
                v2: get(i, "v2_mph") * MPH,
                omega1: get(i, "w1_degps") * DEG,
                omega2: get(i, "w2_degps") * DEG,
                theta_n: get(i, "theta_n_deg") * DEG,
                e: get(i, "e"),
                ratio: get(i, "mu_fraction_of_critical"),
            };
            let (out, st) = momentum::solve(&inp, RatioMode::FractionOfCritical);
            assert_eq!(st, Status::Ok);
            let arr = out.to_array();
            check_outputs(id, &case["outputs"], |f| arr[MomentumOutput::NAMES.iter().position(|n| *n == f).unwrap()]);
        } else {
            let inp = EnergyInput {
                m1: g[0],
                m2: g[1],
                k1: g[2],
                k2: g[3],
                x1: g[4],
                y1: g[5],
                x2: g[6],
                y2: g[7],
                theta: g[8],
                energy: get(i, "energy_lbfft") * LBF_FT,
                theta_e: get(i, "theta_E_deg") * DEG,
                e: get(i, "e"),
                separation_vx: 0.0,
                separation_vy: 0.0,
                omega1: 0.0,
                omega2: 0.0,
                known_v1: f64::NAN,
                known_v2: f64::NAN,
            };
            let (out, st) = energy::solve(&inp, Contact::Pinned);
            assert_eq!(st, Status::Ok);
            let arr = out.to_array();
            check_outputs(id, &case["outputs"], |f| arr[energy::EnergyOutput::NAMES.iter().position(|n| *n == f).unwrap()]);
        }
        checked += 1;
    }
    assert_eq!(checked, 4);
}

/// splitmix64: a tiny deterministic generator so these tests need no rand crate.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn random_momentum(rng: &mut Rng) -> MomentumInput {
    MomentumInput {
        m1: rng.range(500.0, 3000.0),
        m2: rng.range(500.0, 3000.0),
        k1: rng.range(0.8, 2.0),
        k2: rng.range(0.8, 2.0),
        x1: rng.range(-1.0, 1.0),
        y1: rng.range(-2.5, 2.5),
        x2: rng.range(-1.0, 1.0),
        y2: rng.range(-2.5, 2.5),
        theta: rng.range(-3.1, 3.1),
        v1: rng.range(0.0, 30.0),
        v2: rng.range(0.0, 30.0),
        omega1: rng.range(-1.0, 1.0),
        omega2: rng.range(-1.0, 1.0),
        theta_n: rng.range(-3.1, 3.1),
        e: rng.range(0.0, 0.5),
        ratio: rng.range(0.0, 1.0),
    }
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-9 * scale.max(1.0)
}

#[test]
fn momentum_conserves_momentum_and_the_energy_identity() {
    let mut rng = Rng(7);
    let mut ok = 0;
    for _ in 0..20_000 {
        let inp = random_momentum(&mut rng);
        let (o, st) = momentum::solve(&inp, RatioMode::FractionOfCritical);
        if st != Status::Ok {
            continue;
        }
        ok += 1;
        let (st_, ct) = inp.theta.sin_cos();
        let p_before = (inp.m2 * -inp.v2 * st_, inp.m1 * inp.v1 + inp.m2 * inp.v2 * ct);
        let p_after = (inp.m1 * o.v1x_after + inp.m2 * o.v2x_after, inp.m1 * o.v1y_after + inp.m2 * o.v2y_after);
        let scale = inp.m1 * 30.0;
        assert!(close(p_before.0, p_after.0, scale) && close(p_before.1, p_after.1, scale));
        // Angular momentum about the contact point P: CG_i = P - r_i.
        let r2 = (ct * inp.x2 - st_ * inp.y2, st_ * inp.x2 + ct * inp.y2);
        let ang = |vx1: f64, vy1: f64, w1: f64, vx2: f64, vy2: f64, w2: f64| {
            inp.m1 * (-inp.x1 * vy1 + inp.y1 * vx1)
                + inp.m1 * inp.k1 * inp.k1 * w1
                + inp.m2 * (-r2.0 * vy2 + r2.1 * vx2)
                + inp.m2 * inp.k2 * inp.k2 * w2
        };
        let l0 = ang(0.0, inp.v1, inp.omega1, -inp.v2 * st_, inp.v2 * ct, inp.omega2);
        let l1 = ang(o.v1x_after, o.v1y_after, o.omega1_after, o.v2x_after, o.v2y_after, o.omega2_after);
        assert!(close(l0, l1, scale * 3.0), "angular momentum {l0} vs {l1}");
        // §2: T_before - T_after = -J·(u_before + u_after)/2
        let ident = -(o.impulse_x * (o.closing_vx + o.separation_vx) + o.impulse_y * (o.closing_vy + o.separation_vy)) / 2.0;
        assert!(close(o.energy_loss, ident, 0.5 * scale * 30.0), "{} vs {ident}", o.energy_loss);
        assert!(o.energy_loss >= -momentum::ENERGY_RTOL * 0.5 * scale * 60.0 * 30.0);
        assert!(o.impulse_n > 0.0);
    }
    assert!(ok > 5_000, "too few physical samples: {ok}");
}

#[test]
fn pinned_e0_energy_loss_is_never_negative_and_independent_of_theta_n() {
    let mut rng = Rng(11);
    for _ in 0..5_000 {
        let mut inp = random_momentum(&mut rng);
        inp.e = 0.0;
        inp.ratio = 1.0;
        let (a, sa) = momentum::solve(&inp, RatioMode::FractionOfCritical);
        inp.theta_n += 0.7;
        let (b, sb) = momentum::solve(&inp, RatioMode::FractionOfCritical);
        if sa == Status::Ok && sb == Status::Ok {
            assert!(a.energy_loss >= 0.0);
            assert!(close(a.energy_loss, b.energy_loss, a.energy_loss.abs()));
            assert!(close(a.v1x_after, b.v1x_after, 30.0));
            assert!(close(a.omega2_after, b.omega2_after, 10.0));
        }
    }
}

/// Aligns n with the impulse (mu0 = 0, §5) by iterating theta_n = pdof_x + 90°.
fn align_normal(inp: &mut MomentumInput) -> Option<MomentumOutput> {
    for _ in 0..200 {
        let (m, st) = momentum::solve(inp, RatioMode::FractionOfCritical);
        if st != Status::Ok {
            return None;
        }
        if m.mu0.abs() < 1e-13 {
            return Some(m);
        }
        inp.theta_n = m.pdof_x + std::f64::consts::FRAC_PI_2;
    }
    None
}

/// §5: the energy method, fed a momentum result, recovers the momentum inputs, for pinned
/// e = 0, pinned with restitution (n aligned with the impulse) and sliding.
#[test]
fn energy_method_inverts_momentum_method() {
    let mut rng = Rng(3);
    let mut checked = [0usize; 3];
    for trial in 0..9_000 {
        let mode = trial % 3;
        let mut inp = random_momentum(&mut rng);
        inp.omega1 = rng.range(-1.0, 1.0) * (mode == 2) as u8 as f64;
        inp.omega2 = 0.0;
        let result = match mode {
            0 => {
                inp.e = 0.0;
                inp.ratio = 1.0;
                let (m, st) = momentum::solve(&inp, RatioMode::FractionOfCritical);
                (st == Status::Ok).then_some(m)
            }
            1 => {
                inp.ratio = 1.0;
                align_normal(&mut inp)
            }
            _ => {
                inp.ratio = rng.range(0.0, 0.9);
                let (m, st) = momentum::solve(&inp, RatioMode::FractionOfCritical);
                (st == Status::Ok).then_some(m)
            }
        };
        let Some(m) = result else { continue };
        if inp.theta.sin().abs() < 0.05 {
            continue;
        }
        let sideswipe = mode == 2;
        let e_inp = EnergyInput {
            m1: inp.m1,
            m2: inp.m2,
            k1: inp.k1,
            k2: inp.k2,
            x1: inp.x1,
            y1: inp.y1,
            x2: inp.x2,
            y2: inp.y2,
            theta: inp.theta,
            energy: m.energy_loss,
            theta_e: m.pdof_x + std::f64::consts::FRAC_PI_2,
            e: if sideswipe { 0.0 } else { inp.e },
            separation_vx: m.separation_vx,
            separation_vy: m.separation_vy,
            omega1: inp.omega1,
            omega2: inp.omega2,
            known_v1: f64::NAN,
            known_v2: f64::NAN,
        };
        let contact = if sideswipe { Contact::Sideswipe } else { Contact::Pinned };
        let (en, est) = energy::solve(&e_inp, contact);
        assert!(est.is_valid(), "{est:?}");
        // One speed known (§4): the other from the closing speed along f alone, and the
        // known one consistent with the two-equation solution.
        for (known_v1, known_v2) in [(inp.v1, f64::NAN), (f64::NAN, inp.v2)] {
            let (k, kst) = energy::solve(&EnergyInput { known_v1, known_v2, ..e_inp }, contact);
            if kst == Status::SingularHeading {
                continue;
            }
            assert!(kst.is_valid(), "{kst:?}");
            let tol = 1e-6 * (inp.v1.abs() + inp.v2.abs()).max(1.0) * k.speed_amplification.max(1.0);
            assert!((k.v1 - inp.v1).abs() < tol && (k.v2 - inp.v2).abs() < tol, "known speed: {} {} vs {} {}", k.v1, k.v2, inp.v1, inp.v2);
            assert!(k.speed_consistency.abs() < tol * en.speed_amplification, "consistency {}", k.speed_consistency);
            assert_eq!(k.delta_v1.to_bits(), en.delta_v1.to_bits(), "ΔV does not depend on the speeds");
        }
        let tol = 1e-6 * (inp.v1.abs() + inp.v2.abs()).max(1.0);
        let pairs = [
            (en.v1, inp.v1),
            (en.v2, inp.v2),
            (en.v1x_after, m.v1x_after),
            (en.v1y_after, m.v1y_after),
            (en.v2x_after, m.v2x_after),
            (en.v2y_after, m.v2y_after),
            (en.omega1_after, m.omega1_after),
            (en.omega2_after, m.omega2_after),
            (en.delta_v1, m.delta_v1),
            (en.delta_v2, m.delta_v2),
            (en.closing_speed_before, m.closing_speed_before),
            (en.closing_speed_after, m.closing_speed_after),
        ];
        for (k, (a, b)) in pairs.iter().enumerate() {
            assert!((a - b).abs() < tol, "mode {mode} pair {k}: {a} vs {b}");
        }
        checked[mode] += 1;
    }
    assert!(checked.iter().all(|&c| c > 500), "checked per mode: {checked:?}");
}

#[test]
fn crush_energy_matches_closed_forms() {
    // Uniform crush C over width L: E0 = L (A C + B C²/2 + G).
    let (a, b, c, l) = (35_000.0, 1.2e6, 0.3, 1.5);
    let e0 = crush::campbell_energy(&[c, c, c], &[0.0, 0.7, l], a, b);
    let expect = l * (a * c + b * c * c / 2.0 + a * a / (2.0 * b));
    assert!((e0 - expect).abs() < 1e-9 * expect);
    // Triangle 0 → C over L: area C L/2, centroid at 2L/3 and depth C/3 · ... = ∫c²/2 / area.
    let cen = crush::centroid(&[0.0, c], &[0.0, l]);
    assert!((cen.area - c * l / 2.0).abs() < 1e-15);
    assert!((cen.w - 2.0 * l / 3.0).abs() < 1e-12);
    assert!((cen.c - (c * c * l / 6.0) / (c * l / 2.0)).abs() < 1e-12);
    // Zero crush: no centroid.
    assert!(crush::centroid(&[0.0, 0.0], &[0.0, 1.0]).w.is_nan());
    assert_eq!(crush::direction_factor(std::f64::consts::FRAC_PI_2), None);
    assert!((crush::direction_factor(0.3).unwrap() - (1.0 + 0.3f64.tan().powi(2))).abs() < 1e-14);
    assert!(crush::validate_profile("d", "p", &[0.1, -0.1], &[0.0, 1.0]).is_err());
    assert!(crush::validate_profile("d", "p", &[0.1, 0.1], &[1.0, 1.0]).is_err());
    assert!(crush::validate_profile("d", "p", &[0.1], &[1.0]).is_err());
}

#[test]
fn crash3_is_crush_then_energy() {
    let inp = Crash3Input {
        m1: 1800.0,
        m2: 1500.0,
        k1: 1.35,
        k2: 1.3,
        width1: 1.8,
        a1: 1.9,
        b1: 2.5,
        width2: 1.75,
        a2: 1.8,
        b2: 2.4,
        A1: 50_000.0,
        B1: 1.0e6,
        A2: 40_000.0,
        B2: 9.0e5,
        theta_e: 0.2,
        theta: 1.3,
        e: 0.1,
        omega1: 0.0,
        omega2: 0.0,
        known_v1: f64::NAN,
        known_v2: f64::NAN,
    };
    let d1 = [0.1, 0.3, 0.4, 0.35, 0.2, 0.05];
    let w = [0.0, 0.3, 0.6, 0.9, 1.2, 1.5];
    let prof = Profiles { depths1: &d1, positions1: &w, face1: Face::Front, depths2: &d1, positions2: &w, face2: Face::Left };
    let (out, st) = crash3::solve(&inp, &prof);
    assert!(matches!(st, Status::Ok | Status::NegativeSpeed));
    let e1 = crush::campbell_energy(&d1, &w, 50_000.0, 1.0e6) / 0.2f64.cos().powi(2);
    assert!((out[0] - e1).abs() < 1e-9 * e1);
    let zero = Profiles { depths1: &[0.0; 6], ..prof };
    assert_eq!(crash3::solve(&inp, &zero).1, Status::ZeroCrushArea);
    let parallel = Crash3Input { theta_e: std::f64::consts::FRAC_PI_2, ..inp };
    assert_eq!(crash3::solve(&parallel, &prof).1, Status::ForceParallelToFace);
    // A force from behind the crushed front (α = 115°) comes from inside vehicle 1 (§6):
    // crush values kept, energy-method outputs NaN.
    let (out, st) = crash3::solve(&Crash3Input { theta_e: 2.0, ..inp }, &prof);
    assert_eq!(st, Status::ForceFromInside);
    assert!(out[0].is_finite() && out[crash3::OUTPUT_LEN - 1].is_nan() && out[Crash3Crush::LEN].is_nan());
    // 51.6° from the front's normal: beyond CRASH3's 45°, flagged with every value kept.
    let (out, st) = crash3::solve(&Crash3Input { theta_e: 0.9, ..inp }, &prof);
    assert_eq!(st, Status::SteepForceAngle);
    assert!(out[..crash3::OUTPUT_LEN - 1].iter().all(|v| v.is_finite()));
}

#[test]
fn nondimensional_identities() {
    let mut rng = Rng(5);
    for _ in 0..1000 {
        let inp = NondimInput {
            m2_over_m1: rng.range(0.2, 5.0),
            hbar1: rng.range(0.0, 3.0),
            hbar2: rng.range(0.0, 3.0),
            e: rng.range(0.0, 1.0),
            sigma1: rng.range(-2.0, 1.0),
        };
        let (o, st) = nondim::solve(&inp);
        assert_eq!(st, Status::Ok);
        assert!((o.energy1 + o.energy1_omega - o.energy1p).abs() < 1e-12);
        assert!((o.energy2 + o.energy2_omega - o.energy2p).abs() < 1e-12);
        assert!((o.energy_loss - 0.5 * o.m_eff * (1.0 - inp.e * inp.e)).abs() < 1e-12);
    }
}

#[test]
fn invalid_samples_are_flagged_not_fatal() {
    let mut rng = Rng(1);
    let mut inp = random_momentum(&mut rng);
    for bad in [f64::NAN, f64::INFINITY, -1.0, 0.0] {
        inp.m1 = bad;
        let (o, st) = momentum::solve(&inp, RatioMode::FractionOfCritical);
        assert_eq!(st, Status::InvalidInput);
        assert!(o.to_array().iter().all(|v| v.is_nan()));
    }
    assert_eq!(momentum::validate(&inp, RatioMode::FractionOfCritical).unwrap_err().arg, "m1");
}

#[test]
fn batch_is_identical_for_any_thread_count() {
    let n = 50_000;
    let mut rng = Rng(9);
    let samples: Vec<MomentumInput> = (0..n).map(|_| random_momentum(&mut rng)).collect();
    let cols: Vec<Vec<f64>> = (0..MomentumInput::LEN).map(|k| samples.iter().map(|s| s.to_array()[k]).collect()).collect();
    let col_refs: [Col; MomentumInput::LEN] = core::array::from_fn(|k| Col::per_sample(&cols[k]));
    let go = |threads| batch::install(Some(threads), || batch::run(n, momentum::kernel(&col_refs, RatioMode::FractionOfCritical))).unwrap();
    let (a, b) = (go(1), go(3));
    assert_eq!(a.status, b.status);
    for k in 0..MomentumOutput::LEN {
        let same = a.columns[k].iter().zip(&b.columns[k]).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "column {k} differs");
    }
    let (o, s) = momentum::solve(&samples[12_345], RatioMode::FractionOfCritical);
    assert_eq!(a.status[12_345], s as u8);
    assert_eq!(a.columns[6][12_345].to_bits(), o.delta_v1.to_bits());
}
