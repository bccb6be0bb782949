//! The §10 output contract, checked on arbitrary bytes.
//!
//! The cargo-fuzz targets in `rust/fuzz` and the regression tests that replay their crash
//! inputs (`tests/fuzz_regressions.rs`) both call these functions, so the contract lives in
//! one place. Each decodes raw bytes into one sample (every f64 bit pattern is reachable:
//! NaN payloads, ±inf, subnormals, ±0), solves it and panics if the result breaks the
//! contract: an INVALID_INPUT sample has every output NaN, a valid one (OK, NEGATIVE_SPEED)
//! has every output finite, no output is ever infinite, and the validator agrees with the
//! status (a sample it rejects is INVALID_INPUT).

use crate::kernel::status::Status;
use crate::physics::crash3::{self, Crash3Input, Profiles};
use crate::physics::crush::{self, Face};
use crate::physics::energy::{self, Contact, EnergyInput};
use crate::physics::momentum::{self, MomentumInput, RatioMode};
use crate::physics::nondim::{self, NondimInput};
use crate::stats::accum::Accumulator;

/// Reads little-endian values off the front of a byte string; past its end, zeros.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let (first, rest) = self.0.split_first().map_or((0, &[][..]), |(f, r)| (*f, r));
        self.0 = rest;
        first
    }

    fn f64(&mut self) -> f64 {
        let mut b = [0u8; 8];
        for x in &mut b {
            *x = self.u8();
        }
        f64::from_le_bytes(b)
    }

    fn array<const N: usize>(&mut self) -> [f64; N] {
        core::array::from_fn(|_| self.f64())
    }

    /// A profile of 0 to 11 points.
    fn profile(&mut self) -> Vec<f64> {
        let n = (self.u8() % 12) as usize;
        (0..n).map(|_| self.f64()).collect()
    }

    fn face(&mut self) -> Face {
        [Face::Front, Face::Right, Face::Rear, Face::Left][(self.u8() % 4) as usize]
    }
}

/// Panics unless `out` and `status` keep the §10 contract (see the module docs).
pub fn assert_contract(out: &[f64], status: Status, rejected: bool) {
    if rejected {
        assert_eq!(status, Status::InvalidInput, "the validator rejects the input but the status is {status:?}");
    }
    match status {
        Status::InvalidInput => assert!(out.iter().all(|v| v.is_nan()), "INVALID_INPUT with non-NaN outputs {out:?}"),
        s if s.is_valid() => assert!(out.iter().all(|v| v.is_finite()), "{s:?} with non-finite outputs {out:?}"),
        s => assert!(!out.iter().any(|v| v.is_infinite()), "{s:?} with infinite outputs {out:?}"),
    }
}

/// Momentum method (§3) in all three impulse-ratio forms.
pub fn momentum(data: &[u8]) {
    let mut b = Bytes(data);
    let inp = MomentumInput::from_array(&b.array());
    let mode = [RatioMode::FractionOfCritical, RatioMode::Absolute, RatioMode::FrictionLimit][(b.u8() % 3) as usize];
    let (out, status) = momentum::solve(&inp, mode);
    assert_contract(&out.to_array(), status, momentum::validate(&inp, mode).is_err());
}

/// Energy method (§4), pinned and sideswipe.
pub fn energy(data: &[u8]) {
    let mut b = Bytes(data);
    let inp = EnergyInput::from_array(&b.array());
    let contact = if b.u8() % 2 == 0 { Contact::Pinned } else { Contact::Sideswipe };
    let (out, status) = energy::solve(&inp, contact);
    assert_contract(&out.to_array(), status, energy::validate(&inp, contact).is_err());
}

/// Non-dimensional model (§8).
pub fn nondimensional(data: &[u8]) {
    let inp = NondimInput::from_array(&Bytes(data).array());
    let (out, status) = nondim::solve(&inp);
    assert_contract(&out.to_array(), status, nondim::validate(&inp).is_err());
}

/// Crush energy, centroid and contact point (§6) of profiles of 0 to 11 points, depths and
/// positions of possibly different lengths.
pub fn crush(data: &[u8]) {
    let mut b = Bytes(data);
    let (depths, positions) = (b.profile(), b.profile());
    let [a, bb, alpha, width, ca, cb] = b.array();
    let face = b.face();
    let (out, status) = crush::energy_sample(&depths, &positions, a, bb, alpha);
    assert_contract(&out, status, crush::validate_energy(&depths, &positions, a, bb, alpha).is_err());
    let (out, status) = crush::centroid_sample(&depths, &positions);
    assert_contract(&out, status, crush::validate_profile("depths", "positions", &depths, &positions).is_err());
    let (out, status) = crush::contact_point_sample(&depths, &positions, face, width, ca, cb);
    let rejected =
        crush::validate_dimensions(width, ca, cb).is_err() || crush::validate_profile("depths", "positions", &depths, &positions).is_err();
    assert_contract(&out, status, rejected);
}

/// CRASH3 from two profiles (§4 + §6).
pub fn crash3(data: &[u8]) {
    let mut b = Bytes(data);
    let inp = Crash3Input::from_array(&b.array());
    let (d1, p1, d2, p2) = (b.profile(), b.profile(), b.profile(), b.profile());
    let prof = Profiles { depths1: &d1, positions1: &p1, face1: b.face(), depths2: &d2, positions2: &p2, face2: b.face() };
    let (out, status) = crash3::solve(&inp, &prof);
    assert_contract(&out, status, crash3::validate(&inp, &prof).is_err());
}

/// A Monte Carlo checkpoint's accumulator read from arbitrary bytes: either an error, or an
/// accumulator whose statistics can be read, merged with itself and written back unchanged.
pub fn accumulator(data: &[u8]) {
    let Ok(acc) = Accumulator::from_bytes(data) else { return };
    assert_eq!(acc.to_bytes(), data, "a decoded accumulator must re-encode to the same bytes");
    for k in 0..acc.outputs.len() {
        let _ = (acc.mean(k), acc.std(k), acc.quantile(k, 0.5), acc.quantile(k, 0.0), acc.quantile(k, 1.0));
    }
    let mut twice = acc.clone();
    let _ = twice.merge(&acc);
}
