//! The non-dimensional model and the "impulse in power" energy partition (docs/model.md §8).
//!
//! Characteristic mass m1, velocity s_before, length k1; four ratios (M̄2, h̄1, h̄2, e) fix every
//! non-dimensional velocity change, and sigma1 (vehicle 1's P velocity along f) places the
//! branch energies.

use crate::kernel::status::{check, Invalid, Status};
use crate::kernel::{self, Col};

record! {
    /// Inputs of the non-dimensional model.
    pub struct NondimInput {
        /// M̄2 = m2 / m1
        m2_over_m1,
        /// h̄_i = h_i² / k_i²
        hbar1, hbar2,
        e,
        /// vehicle 1's P velocity along f before impact (vehicle 2's is sigma1 + 1)
        sigma1,
    }
}

record! {
    /// Non-dimensional outputs (§8); `energy*` are branch energy changes, `velocity*` the
    /// average velocity of each branch over the impact (ΔĒ / Ī).
    pub struct NondimOutput {
        gamma1, gamma2, m_eff, impulse,
        delta_v1p, delta_v2p, delta_v1, delta_v2, delta_v1_omega, delta_v2_omega,
        energy1p, energy2p, energy1, energy2, energy1_omega, energy2_omega, energy_loss,
        velocity1p, velocity2p, velocity1, velocity2, velocity1_omega, velocity2_omega,
    }
}

pub fn validate(inp: &NondimInput) -> Result<(), Invalid> {
    check::positive("m2_over_m1", inp.m2_over_m1)?;
    check::non_negative("hbar1", inp.hbar1)?;
    check::non_negative("hbar2", inp.hbar2)?;
    check::finite("e", inp.e)?;
    check::unit_closed("e", inp.e)?;
    check::finite("sigma1", inp.sigma1)
}

/// Evaluates the §8 model for one sample, with the §10 overflow guard.
#[inline]
pub fn solve(inp: &NondimInput) -> (NondimOutput, Status) {
    let (out, status) = solve_unguarded(inp);
    out.checked(status)
}

/// Evaluates the §8 model for one sample.
#[inline]
fn solve_unguarded(inp: &NondimInput) -> (NondimOutput, Status) {
    if validate(inp).is_err() {
        return (NondimOutput::nan(), Status::InvalidInput);
    }
    let m2 = inp.m2_over_m1;
    let one_e = 1.0 + inp.e;
    let (g1, g2) = (1.0 / (1.0 + inp.hbar1), 1.0 / (1.0 + inp.hbar2));
    let (meq1, meq2) = (g1, m2 * g2);
    let m_eff = meq1 * meq2 / (meq1 + meq2);
    let impulse = m_eff * one_e;
    // ΔV̄_iP = Ī / M̄eq,i, the same as the §8 ratio forms.
    let (dv1p, dv2p) = (impulse / meq1, impulse / meq2);
    let (dv1, dv2) = (g1 * dv1p, g2 * dv2p);
    let (dv1w, dv2w) = ((1.0 - g1) * dv1p, (1.0 - g2) * dv2p);
    let (s1, s2) = (inp.sigma1, inp.sigma1 + 1.0);
    // ½ M (σ² - (σ ± Δ)²) = ∓ M Δ (σ ± Δ/2)
    let branch = |mass: f64, sigma: f64, dv: f64| -mass * dv * (sigma + 0.5 * dv);
    let e1p = branch(meq1, s1, dv1p);
    let e2p = branch(meq2, -s2, dv2p);
    // Rotational branch -½ (M k²/h²) ΔV̄ω² written as -½ M h̄ γ² ΔV̄P², finite at h̄ = 0.
    let e1w = -0.5 * inp.hbar1 * g1 * g1 * dv1p * dv1p;
    let e2w = -0.5 * m2 * inp.hbar2 * g2 * g2 * dv2p * dv2p;
    let e1 = branch(1.0, s1, dv1);
    let e2 = branch(m2, -s2, dv2);
    let out = NondimOutput {
        gamma1: g1,
        gamma2: g2,
        m_eff,
        impulse,
        delta_v1p: dv1p,
        delta_v2p: dv2p,
        delta_v1: dv1,
        delta_v2: dv2,
        delta_v1_omega: dv1w,
        delta_v2_omega: dv2w,
        energy1p: e1p,
        energy2p: e2p,
        energy1: e1,
        energy2: e2,
        energy1_omega: e1w,
        energy2_omega: e2w,
        energy_loss: e1p + e2p,
        velocity1p: e1p / impulse,
        velocity2p: e2p / impulse,
        velocity1: e1 / impulse,
        velocity2: e2 / impulse,
        velocity1_omega: e1w / impulse,
        velocity2_omega: e2w / impulse,
    };
    (out, Status::Ok)
}

/// The batch kernel: sample `i` of input columns in [`NondimInput::NAMES`] order, solved by
/// [`solve`]. Drive it with [`crate::batch::run`] or [`crate::batch::run_into`].
pub fn kernel<'a>(cols: &'a [Col<'a>; NondimInput::LEN]) -> impl Fn(usize) -> ([f64; NondimOutput::LEN], Status) + Sync + 'a {
    move |i| {
        let (o, s) = solve(&NondimInput::from_array(&kernel::row(cols, i)));
        (o.to_array(), s)
    }
}
