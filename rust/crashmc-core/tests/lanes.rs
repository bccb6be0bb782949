//! The lane kernels (eight samples per step, on every instruction set this CPU has) give
//! exactly the scalar `solve` of each sample: outputs bit for bit and status, for ordinary
//! samples and for every kind of odd one mixed into the same lane groups.

use crashmc_core::batch;
use crashmc_core::kernel::{self, Col, Kernel, PointCol, ProfileCol};
use crashmc_core::physics::crash3::{self, Crash3Input, ProfileCols};
use crashmc_core::physics::crush::Face;
use crashmc_core::physics::energy::{self, Contact, EnergyInput};
use crashmc_core::physics::momentum::{self, MomentumInput, MomentumOutput, RatioMode};
use crashmc_core::simd::Isa;
use crashmc_core::Status;

struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// Values that exercise the fallbacks: invalid, overflowing, huge angles, zeros.
const ODD: [f64; 12] = [f64::NAN, f64::INFINITY, -f64::INFINITY, -1.0, 0.0, -0.0, 1e-300, 1e300, 1.0e7, -40.0, 5e-324, 2.0];

/// Columns of `n` samples from `plausible`, with about 3% of the values replaced by odd ones.
fn columns<const N: usize>(n: usize, rng: &mut Lcg, plausible: impl Fn(&mut Lcg) -> [f64; N]) -> Vec<Vec<f64>> {
    let rows: Vec<[f64; N]> = (0..n)
        .map(|_| {
            let mut r = plausible(rng);
            for v in r.iter_mut() {
                if rng.next() < 0.03 {
                    *v = ODD[(rng.next() * ODD.len() as f64) as usize % ODD.len()];
                }
            }
            r
        })
        .collect();
    (0..N).map(|k| rows.iter().map(|r| r[k]).collect()).collect()
}

/// Per-sample columns, except the second and the last broadcast (their first value).
fn col_refs<const N: usize>(cols: &[Vec<f64>]) -> [Col<'_>; N] {
    core::array::from_fn(|k| if k == 1 || k == N - 1 { Col::broadcast(&cols[k][0]) } else { Col::per_sample(&cols[k]) })
}

/// Runs `kernel` on every supported instruction set and checks each sample against `scalar`.
fn check<const O: usize, K: Kernel<O> + Copy>(n: usize, kernel: K, scalar: impl Fn(usize) -> ([f64; O], u8), what: &str) {
    let mut ran = 0;
    for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
        ran += 1;
        let out = batch::install(Some(2), || batch::run_isa(isa, n, kernel)).unwrap();
        let mut statuses = [0usize; Status::ALL.len()];
        for i in 0..n {
            let (want, st) = scalar(i);
            statuses[st as usize] += 1;
            assert_eq!(out.status[i], st, "{what} {isa:?}: status of sample {i}");
            for (k, w) in want.iter().enumerate() {
                assert_eq!(
                    out.columns[k][i].to_bits(),
                    w.to_bits(),
                    "{what} {isa:?}: output {k} of sample {i}: {} vs {}",
                    out.columns[k][i],
                    w
                );
            }
        }
        // The mix must reach the fast path (the statuses with a full result), the flagged
        // statuses and the fallbacks alike.
        let full: usize = Status::ALL.iter().filter(|s| s.is_valid()).map(|&s| statuses[s as usize]).sum();
        assert!(full > n / 10 && statuses[1] > n / 100, "{what}: status mix {statuses:?}");
        assert!(statuses[2..].iter().filter(|c| **c > n / 1000).count() >= 2, "{what}: status mix {statuses:?}");
    }
    assert!(ran >= 1);
}

fn momentum_row(r: &mut Lcg) -> [f64; MomentumInput::LEN] {
    MomentumInput {
        m1: r.range(800.0, 2500.0),
        m2: r.range(800.0, 2500.0),
        k1: r.range(1.0, 1.6),
        k2: r.range(1.0, 1.6),
        x1: r.range(-0.9, 0.9),
        y1: r.range(1.5, 2.3),
        x2: r.range(-0.9, 0.9),
        y2: r.range(1.5, 2.3),
        theta: r.range(-3.0, 3.0),
        v1: r.range(5.0, 30.0),
        v2: r.range(-5.0, 30.0),
        omega1: r.range(-1.0, 1.0),
        omega2: 0.0,
        theta_n: r.range(-1.0, 1.0),
        e: r.range(0.0, 0.3),
        ratio: r.range(0.0, 1.2),
    }
    .to_array()
}

#[test]
fn momentum_lanes_equal_scalar() {
    let n = 20_003; // not a multiple of the lane count
    let cols = columns(n, &mut Lcg(5), momentum_row);
    let refs = col_refs::<{ MomentumInput::LEN }>(&cols);
    for mode in [RatioMode::FractionOfCritical, RatioMode::Absolute, RatioMode::FrictionLimit] {
        check(
            n,
            momentum::kernel(&refs, mode),
            |i| {
                let (o, s) = momentum::solve(&MomentumInput::from_array(&kernel::row(&refs, i)), mode);
                (o.to_array(), s as u8)
            },
            &format!("momentum {mode:?}"),
        );
    }
}

#[test]
fn energy_lanes_equal_scalar() {
    let n = 20_005;
    let cols = columns(n, &mut Lcg(6), |r| {
        EnergyInput {
            m1: r.range(800.0, 2500.0),
            m2: r.range(800.0, 2500.0),
            k1: r.range(1.0, 1.6),
            k2: r.range(1.0, 1.6),
            x1: r.range(-0.9, 0.9),
            y1: r.range(1.5, 2.3),
            x2: r.range(-0.9, 0.9),
            y2: r.range(1.5, 2.3),
            theta: if r.next() < 0.05 { 0.0 } else { r.range(-3.0, 3.0) },
            energy: r.range(0.0, 2e5),
            theta_e: r.range(-3.5, 3.5),
            e: r.range(0.0, 0.3),
            separation_vx: r.range(-2.0, 2.0),
            separation_vy: r.range(-2.0, 2.0),
            omega1: 0.0,
            omega2: r.range(-0.5, 0.5),
            known_v1: known(r),
            known_v2: known(r),
        }
        .to_array()
    });
    let refs = col_refs::<{ EnergyInput::LEN }>(&cols);
    for contact in [Contact::Pinned, Contact::Sideswipe] {
        check(
            n,
            energy::kernel(&refs, contact),
            |i| {
                let (o, s) = energy::solve(&EnergyInput::from_array(&kernel::row(&refs, i)), contact);
                (o.to_array(), s as u8)
            },
            &format!("energy {contact:?}"),
        );
    }
}

fn crash3_row(r: &mut Lcg) -> [f64; Crash3Input::LEN] {
    [
        r.range(800.0, 2500.0),
        r.range(800.0, 2500.0),
        r.range(1.0, 1.6),
        r.range(1.0, 1.6),
        r.range(1.6, 2.0),
        r.range(1.5, 2.0),
        r.range(2.4, 2.8),
        r.range(1.6, 2.0),
        r.range(1.5, 2.0),
        r.range(2.4, 2.8),
        r.range(3e4, 6e4),
        r.range(5e5, 1.5e6),
        r.range(3e4, 6e4),
        r.range(5e5, 1.5e6),
        r.range(-3.5, 3.5),
        r.range(-3.2, 3.2),
        r.range(0.0, 0.3),
        0.0,
        r.range(-0.5, 0.5),
        known(r),
        known(r),
    ]
}

/// A known speed now and then (both known, an invalid sample, about 2 % of the time).
fn known(r: &mut Lcg) -> f64 {
    if r.range(0.0, 1.0) < 0.15 {
        r.range(-5.0, 30.0)
    } else {
        f64::NAN
    }
}

#[test]
fn crash3_lanes_equal_scalar() {
    let n = 10_007;
    let mut rng = Lcg(7);
    let cols = columns(n, &mut rng, crash3_row);
    let refs = col_refs::<{ Crash3Input::LEN }>(&cols);
    // Per-sample depths with zero, negative and NaN points now and then; shared positions.
    let width = 6;
    let mut depths: Vec<f64> = (0..n * width)
        .map(|_| match rng.next() {
            x if x < 0.005 => f64::NAN,
            x if x < 0.01 => -0.1,
            x if x < 0.10 => 0.0,
            _ => rng.range(0.0, 0.5),
        })
        .collect();
    for row in depths.chunks_mut(width).step_by(29) {
        row.fill(0.0); // zero crush area
    }
    let positions = [0.0, 0.34, 0.68, 1.02, 1.36, 1.70];
    let shared = [0.05, 0.25, 0.40, 0.42, 0.30, 0.10];
    let bad_positions = [0.0, 0.34, 0.34, 1.02, 1.36, 1.70];
    for (faces, pos2) in
        [((Face::Front, Face::Right), &positions), ((Face::Left, Face::Rear), &positions), ((Face::Front, Face::Front), &bad_positions)]
    {
        let prof = ProfileCols {
            depths1: ProfileCol::new(&depths, n, width),
            positions1: ProfileCol::Const(&positions),
            face1: faces.0,
            depths2: ProfileCol::Const(&shared),
            positions2: ProfileCol::Const(pos2),
            face2: faces.1,
        };
        let kernel = crash3::kernel(&refs, &prof);
        let scalar = |i| {
            let (o, s) = crash3::solve(&Crash3Input::from_array(&kernel::row(&refs, i)), &prof.at(i));
            (o, s as u8)
        };
        if pos2 == &bad_positions {
            // Every sample invalid: the lane path must hand all of them to `solve`.
            let out = batch::run_isa(Isa::ALL[0], n, kernel);
            assert!(out.status.iter().all(|s| *s == 1));
            assert!((0..n).all(|i| scalar(i).1 == 1));
        } else {
            check(n, kernel, scalar, &format!("crash3 {faces:?}"));
        }
    }
}

/// The Monte Carlo tiles' point-major profiles (a vector load per lane group's point, rows
/// gathered for the scalar fallback, on the stack up to 16 points and on the heap beyond)
/// give exactly the row-major answers.
#[test]
fn crash3_point_major_profiles_equal_row_major() {
    let n = 4_001;
    let mut rng = Lcg(11);
    let cols = columns(n, &mut rng, crash3_row);
    let refs = col_refs::<{ Crash3Input::LEN }>(&cols);
    for width in [2, 6, 20] {
        let depths: Vec<f64> = (0..n * width)
            .map(|_| match rng.next() {
                x if x < 0.004 => f64::NAN,
                x if x < 0.008 => -0.1,
                x if x < 0.05 => 0.0,
                _ => rng.range(0.0, 0.5),
            })
            .collect();
        let positions: Vec<f64> = (0..width).map(|j| 1.7 * j as f64 / (width - 1) as f64).collect();
        let shared: Vec<f64> = (0..width).map(|j| 0.1 + 0.05 * (j % 3) as f64).collect();
        let point_major: Vec<f64> = (0..width).flat_map(|j| depths.iter().skip(j).step_by(width).copied()).collect();
        let rows = ProfileCols {
            depths1: ProfileCol::new(&depths, n, width),
            positions1: ProfileCol::Const(&positions),
            face1: Face::Front,
            depths2: ProfileCol::Const(&shared),
            positions2: ProfileCol::Const(&positions),
            face2: Face::Right,
        };
        let points = ProfileCols {
            depths1: PointCol::Points { data: &point_major, width, stride: n },
            positions1: PointCol::Const(&positions),
            face1: Face::Front,
            depths2: PointCol::Const(&shared),
            positions2: PointCol::Const(&positions),
            face2: Face::Right,
        };
        let scalar = |i| {
            let (o, s) = crash3::solve(&Crash3Input::from_array(&kernel::row(&refs, i)), &rows.at(i));
            (o, s as u8)
        };
        check(n, crash3::kernel(&refs, &points), scalar, &format!("crash3 point-major, {width} points"));
    }
}

#[test]
fn empty_output_columns_are_skipped_and_change_nothing_else() {
    let n = 5_003;
    let cols = columns(n, &mut Lcg(9), momentum_row);
    let refs = col_refs::<{ MomentumInput::LEN }>(&cols);
    let kernel = momentum::kernel(&refs, RatioMode::FractionOfCritical);
    let full = batch::install(Some(2), || batch::run(n, kernel)).unwrap();
    for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
        let mut kept: Vec<Vec<f64>> = (0..MomentumOutput::LEN).map(|k| if k % 4 == 1 { vec![f64::NAN; n] } else { Vec::new() }).collect();
        let mut status = vec![0u8; n];
        let mut it = kept.iter_mut();
        let outs: [&mut [f64]; MomentumOutput::LEN] = core::array::from_fn(|_| it.next().map(|v| v.as_mut_slice()).unwrap_or_default());
        batch::install(Some(2), || batch::run_isa_into(isa, outs, &mut status, &kernel)).unwrap();
        assert_eq!(status, full.status);
        for (k, col) in kept.iter().enumerate() {
            if k % 4 == 1 {
                assert!(col.iter().zip(&full.columns[k]).all(|(a, b)| a.to_bits() == b.to_bits()), "{isa:?} column {k}");
            } else {
                assert!(col.is_empty());
            }
        }
    }
}

/// A batch whose outputs outgrow the caches is written with non-temporal stores when its
/// columns are 64-byte aligned; the bits are those of plain stores (misaligned columns), on
/// every instruction set, odd samples (the scalar fallback between streamed groups) included.
#[test]
fn non_temporal_outputs_equal_stored_ones() {
    let n = 200_003; // 21 columns of 8 bytes: 33.6 MB, above the non-temporal threshold
    let cols = columns(n, &mut Lcg(5), momentum_row);
    let refs = col_refs::<{ MomentumInput::LEN }>(&cols);
    let kernel = momentum::kernel(&refs, RatioMode::FractionOfCritical);
    // One buffer per column with room to place it at 64 bytes (streamed) or 8 past (stored).
    let mut buffers: Vec<Vec<f64>> = (0..MomentumOutput::LEN).map(|_| vec![f64::NAN; n + 16]).collect();
    let mut run = |isa: Isa, misalign: usize| {
        let mut status = vec![0u8; n];
        let mut it = buffers.iter_mut();
        let outs: [&mut [f64]; MomentumOutput::LEN] = core::array::from_fn(|_| {
            let b = it.next().unwrap();
            let at = b.as_ptr().align_offset(64) + misalign;
            &mut b[at..at + n]
        });
        assert_eq!(outs.iter().all(|c| (c.as_ptr() as usize).is_multiple_of(64)), misalign == 0);
        batch::install(Some(2), || batch::run_isa_into(isa, outs, &mut status, &kernel)).unwrap();
        let at = |b: &Vec<f64>| b.as_ptr().align_offset(64) + misalign;
        (status, buffers.iter().map(|b| b[at(b)..at(b) + n].iter().map(|v| v.to_bits()).collect::<Vec<u64>>()).collect::<Vec<_>>())
    };
    for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
        let stored = run(isa, 1);
        let streamed = run(isa, 0);
        let kinds = (0..8u8).filter(|k| stored.0.iter().filter(|s| *s == k).count() > n / 1000).count();
        assert!(kinds >= 3, "{isa:?}: {kinds} kinds of status; the mix must reach the fallbacks");
        assert!(stored == streamed, "{isa:?}: streamed outputs differ from stored ones");
    }
}

/// `all_finite` (Σ v·0 ≥ 0) is exactly "every field finite", for one sample and per lane,
/// whichever field holds the odd value.
#[test]
fn all_finite_is_every_field_finite() {
    use crashmc_core::simd::lanes::{F64x8, LANES};
    let mut rng = Lcg(13);
    for round in 0..4000 {
        let mut rows = [[0.0; EnergyInput::LEN]; LANES];
        for (l, row) in rows.iter_mut().enumerate() {
            for v in row.iter_mut() {
                *v = rng.range(-1e3, 1e3) * [1.0, 1e300, 1e-300][(round + l) % 3];
            }
            if rng.next() < 0.6 {
                row[(rng.next() * EnergyInput::LEN as f64) as usize] = ODD[(rng.next() * ODD.len() as f64) as usize];
            }
        }
        let lanes: [F64x8; EnergyInput::LEN] = core::array::from_fn(|k| F64x8(core::array::from_fn(|l| rows[l][k])));
        let mask = EnergyInput::from_array(&lanes).all_finite();
        for (l, row) in rows.iter().enumerate() {
            let want = row.iter().all(|v| v.is_finite());
            assert_eq!(EnergyInput::from_array(row).all_finite(), want, "{row:?}");
            assert_eq!(mask.get(l), want, "lane {l}: {row:?}");
        }
    }
}
