//! What a study samples: the model, the jointly sampled pairs with their §7 maps, and the crush
//! profiles. Plain data, validated here; [`super::sampling`] draws from it.

use super::dist::Dist;
use super::error::StudyError;
use crate::physics::crash3::{self, Crash3Input};
use crate::physics::crush::Face;
use crate::physics::energy::{Contact, EnergyInput, EnergyOutput};
use crate::physics::momentum::{MomentumInput, MomentumOutput, RatioMode};
use crate::physics::stiffness;

/// Largest input row (crash3) and output row (crash3 + derived BES) of any model.
pub const MAX_IN: usize = Crash3Input::LEN;
pub const MAX_OUT: usize = crash3::OUTPUT_LEN + 2;

/// The crash3 profile inputs, in the order a study holds them.
pub const PROFILE_NAMES: [&str; 4] = ["depths1", "positions1", "depths2", "positions2"];

/// Barrier equivalent speed sqrt(2 E / m) (m/s) of a vehicle of mass `m` (kg) whose crush
/// absorbed `energy` (J): the derived outputs `bes1`, `bes2` of crash3.
#[inline(always)]
pub fn bes(energy: f64, m: f64) -> f64 {
    (2.0 * energy / m).sqrt()
}

/// The model a study samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Model {
    Momentum(RatioMode),
    Energy(Contact),
    /// crash3 with the two damaged faces; profiles are depths1, positions1, depths2, positions2.
    Crash3 {
        face1: Face,
        face2: Face,
    },
}

impl Model {
    pub fn input_names(&self) -> &'static [&'static str] {
        match self {
            Model::Momentum(_) => &MomentumInput::NAMES,
            Model::Energy(_) => &EnergyInput::NAMES,
            Model::Crash3 { .. } => &Crash3Input::NAMES,
        }
    }

    /// The index of input `name`, or an error naming it.
    pub fn input_index(&self, name: &str) -> Result<usize, StudyError> {
        self.input_names()
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| StudyError::input(name, format!("is not an input of the model (inputs: {})", self.input_names().join(", "))))
    }

    /// Output columns; crash3 adds the barrier equivalent speeds bes_i = sqrt(2 energy_i / m_i).
    pub fn output_names(&self) -> Vec<&'static str> {
        match self {
            Model::Momentum(_) => MomentumOutput::NAMES.to_vec(),
            Model::Energy(_) => EnergyOutput::NAMES.to_vec(),
            Model::Crash3 { .. } => crash3::output_names().chain(["bes1", "bes2"]).collect(),
        }
    }

    /// The index of output `name`, or an error naming the `outputs` option.
    pub fn output_index(&self, name: &str) -> Result<usize, StudyError> {
        let names = self.output_names();
        names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| StudyError::option("outputs", format!("{name:?} is not an output of the model ({})", names.join(", "))))
    }

    pub fn profile_count(&self) -> usize {
        match self {
            Model::Crash3 { .. } => 4,
            _ => 0,
        }
    }

    /// The names of the profile inputs ([`PROFILE_NAMES`] for crash3, none otherwise).
    pub fn profile_names(&self) -> &'static [&'static str] {
        &PROFILE_NAMES[..self.profile_count()]
    }
}

/// How a jointly sampled pair (first, second) becomes two input columns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PairMap {
    /// the pair is the two inputs themselves (e.g. A with B)
    Identity,
    /// (b0, b1) of a barrier line → (A, B) for a test vehicle of `mass` and crush `width` (§7)
    Barrier { mass: f64, width: f64 },
    /// (d0, d1) of an energy line → (A, B) (§7)
    EnergyLine,
}

/// Two inputs sampled jointly through a Gaussian copula with correlation `rho`.
#[derive(Clone, Debug, PartialEq)]
pub struct PairSpec {
    pub a: usize,
    pub b: usize,
    pub first: Dist,
    pub second: Dist,
    pub rho: f64,
    pub map: PairMap,
}

impl PairSpec {
    /// The pair's values (A, B) from the marginals' values (§7 for the stiffness lines).
    #[inline(always)]
    pub fn map(&self, p0: f64, p1: f64) -> (f64, f64) {
        match self.map {
            PairMap::Identity => (p0, p1),
            PairMap::Barrier { mass, width } => stiffness::barrier_ab(mass, p0, p1, width),
            PairMap::EnergyLine => stiffness::energy_line_ab(p0, p1),
        }
    }

    /// [`Self::map`] in place over two columns (the map matched once per column).
    #[inline(always)]
    pub fn map_into(&self, first: &mut [f64], second: &mut [f64]) {
        fn each(a: &mut [f64], b: &mut [f64], f: impl Fn(f64, f64) -> (f64, f64)) {
            for (a, b) in a.iter_mut().zip(b.iter_mut()) {
                (*a, *b) = f(*a, *b);
            }
        }
        // One arm per variant, each calling `map`: inside an arm the variant is known, so the
        // inlined `map` loses its match and the formulas stay in `map` alone.
        match self.map {
            PairMap::Identity => {}
            PairMap::Barrier { .. } => each(first, second, |p0, p1| self.map(p0, p1)),
            PairMap::EnergyLine => each(first, second, |p0, p1| self.map(p0, p1)),
        }
    }

    /// Checks the pair against the model's inputs `names`; errors name the input concerned.
    pub fn validate(&self, names: &[&str]) -> Result<(), StudyError> {
        if self.a >= names.len() || self.b >= names.len() || self.a == self.b {
            return Err(StudyError::option("pairs", "a pair must name two different inputs"));
        }
        let (a, b) = (names[self.a], names[self.b]);
        self.first.validate(a)?;
        self.second.validate(b)?;
        if !(-1.0..=1.0).contains(&self.rho) {
            return Err(StudyError::input(format!("({a}, {b})"), format!("correlation must be in [-1, 1], got {}", self.rho)));
        }
        if let PairMap::Barrier { mass, width } = self.map {
            if !(mass > 0.0 && mass.is_finite()) {
                return Err(StudyError::input(format!("({a}, {b})"), format!("barrier-line test mass must be > 0, got {mass}")));
            }
            if !(width > 0.0 && width.is_finite()) {
                return Err(StudyError::input(format!("({a}, {b})"), format!("barrier-line crush width must be > 0, got {width}")));
            }
        }
        Ok(())
    }
}

/// A sampled vector input (crush profile): point j = mean_j + sd_j z_j + offset_sd z_0.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileSpec {
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
    pub offset_sd: f64,
    /// clip sampled values at 0 (crush depths cannot be negative)
    pub clip_zero: bool,
}

impl ProfileSpec {
    /// Checks the profile; errors name `input`.
    pub fn validate(&self, input: &str) -> Result<(), StudyError> {
        self.rule().map_err(|rule| StudyError::input(input, rule))
    }

    fn rule(&self) -> Result<(), String> {
        if self.mean.len() != self.sd.len() {
            return Err("profile mean and sd must have the same length".into());
        }
        if self.mean.iter().chain(&self.sd).chain([&self.offset_sd]).any(|v| !v.is_finite()) {
            return Err("profile values must be finite".into());
        }
        if self.sd.iter().chain([&self.offset_sd]).any(|&v| v < 0.0) {
            return Err("profile sd and offset_sd must be >= 0".into());
        }
        Ok(())
    }

    /// True when nothing is random: the profile is filled once, never redrawn.
    pub fn is_const(&self) -> bool {
        self.offset_sd == 0.0 && self.sd.iter().all(|&s| s == 0.0)
    }

    /// The profile's values with no random part (clipped like a sample).
    pub fn nominal(&self) -> Vec<f64> {
        self.mean.iter().map(|&m| if self.clip_zero { m.max(0.0) } else { m }).collect()
    }

    /// Standard normals one sample of the profile draws: the offset's, then one per point
    /// with a spread.
    pub fn normals(&self) -> usize {
        usize::from(self.offset_sd > 0.0) + self.sd.iter().filter(|&&s| s > 0.0).count()
    }
}
