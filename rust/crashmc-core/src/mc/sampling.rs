//! The one map from latent draws to model inputs: standard normals and uniforms, a column per
//! random quantity, become the inputs of a tile of samples (inverse CDFs, the Gaussian copula
//! of the pairs and their §7 stiffness maps, the crush profiles).
//!
//! The fused engine feeds it the random stream's draws ([`super::rng`]); a design of
//! uniforms in (0, 1) (a quasi-Monte Carlo design, a sensitivity design) is first turned into
//! the same latent columns by [`Sampler::latent_from_uniforms`] (Φ⁻¹ for the quantities drawn
//! as normals). Both go through [`Sampler::fill`], so there is one sampling implementation.
//!
//! A design's coordinates ([`Sampler::dimensions`]) are, in order: the random scalar inputs in
//! the model's input order (one each), each pair's two marginals (first, second), then each
//! profile's offset (when it has one) and its points with a spread.

use super::dist::{phi_inv_in_place, Dist};
use super::error::StudyError;
use super::spec::{PairSpec, ProfileSpec, MAX_IN};
use crate::simd::lanes::LaneBuf;

/// Samples per tile: the draws of a tile are a column of [`TILE`] values per random
/// quantity, and the inputs a column of [`TILE`] values per input.
///
/// 256: the tile buffers (≈ 140 KB) stay in L2 beside the histograms. Against 128: 2–3 % more
/// samples/s on 2 threads (`crashmc.mc.run`, 10⁷ samples, ten alternating runs of each) and
/// 2 % less time in `profile mc` runs paired on the two cores; 64 was 6 % slower. The tile
/// size orders the draws, so it is part of the random stream: a change of it is a change of
/// checkpoint format. A multiple of [`crate::simd::lanes::LANES`], so that every draw column is
/// whole lane groups.
pub const TILE: usize = 256;

/// Uniforms of a design are clamped into [`U_MIN`], 1 - [`U_MIN`] before Φ⁻¹ or a quantile,
/// so that the coordinates 0 and 1 of a design map to finite values.
pub const U_MIN: f64 = 1e-16;

/// The latent column a design coordinate feeds.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Latent {
    Normal(usize),
    Uniform(usize),
}

/// The sampled inputs of a study: a distribution per scalar input, the jointly sampled pairs,
/// the profiles; and the layout of their latent draws.
#[derive(Clone, Debug)]
pub struct Sampler {
    /// one distribution per model input (pair-mapped inputs hold placeholders)
    pub scalars: Vec<Dist>,
    pub pairs: Vec<PairSpec>,
    pub profiles: Vec<ProfileSpec>,
    /// indices of the scalar inputs that are not constants (the only ones drawn per sample)
    random_scalars: Vec<usize>,
    /// standard normals and uniforms one sample draws
    normals: usize,
    uniforms: usize,
    /// per design coordinate, the latent column it feeds
    design: Vec<Latent>,
}

/// A tile's inputs: a column of [`TILE`] values per scalar input (constants written once),
/// and per profile its points point-major ([`TILE`] values per point), or one row if the
/// profile is constant.
pub struct Tile {
    pub inputs: LaneBuf,
    pub profiles: Vec<LaneBuf>,
}

impl Tile {
    /// Input `k`'s column.
    pub fn input(&self, k: usize) -> &[f64] {
        &self.inputs[k * TILE..(k + 1) * TILE]
    }
}

/// Columns `a` and `b` (different) of an input-major tile buffer.
fn two_columns(inputs: &mut [f64], a: usize, b: usize) -> (&mut [f64], &mut [f64]) {
    let (lo, hi) = (a.min(b), a.max(b));
    let (head, tail) = inputs.split_at_mut(hi * TILE);
    let (x, y) = (&mut head[lo * TILE..(lo + 1) * TILE], &mut tail[..TILE]);
    if a < b {
        (x, y)
    } else {
        (y, x)
    }
}

impl Sampler {
    /// Validates the sampled inputs of a model with inputs `names` and profile inputs
    /// `profile_names`; errors name the input concerned.
    pub fn new(
        names: &[&str],
        profile_names: &[&str],
        scalars: Vec<Dist>,
        pairs: Vec<PairSpec>,
        profiles: Vec<ProfileSpec>,
    ) -> Result<Sampler, StudyError> {
        if scalars.len() != names.len() {
            return Err(StudyError::option("inputs", format!("expected {} input distributions, got {}", names.len(), scalars.len())));
        }
        for (d, name) in scalars.iter().zip(names) {
            // A known speed's constant may be NaN: unknown (§4); m2 may be +inf: a rigid barrier (§2).
            let unknown_speed = name.starts_with("known_v") && matches!(d, Dist::Const(v) if v.is_nan());
            let barrier = *name == "m2" && matches!(d, Dist::Const(v) if *v == f64::INFINITY);
            if !(unknown_speed || barrier) {
                d.validate(name)?;
            }
        }
        for p in &pairs {
            p.validate(names)?;
        }
        if profiles.len() != profile_names.len() {
            return Err(StudyError::option("profiles", format!("expected {} profiles, got {}", profile_names.len(), profiles.len())));
        }
        for (p, name) in profiles.iter().zip(profile_names) {
            p.validate(name)?;
        }
        let random_scalars: Vec<usize> = (0..scalars.len()).filter(|&k| !scalars[k].is_const()).collect();
        let (mut zi, mut ui) = (0, 0);
        let mut design = Vec::new();
        let mut normal = |design: &mut Vec<Latent>| {
            design.push(Latent::Normal(zi));
            zi += 1;
        };
        for &k in &random_scalars {
            if scalars[k].draws_normal() {
                normal(&mut design);
            } else {
                design.push(Latent::Uniform(ui));
                ui += 1;
            }
        }
        for _ in &pairs {
            normal(&mut design);
            normal(&mut design);
        }
        for p in &profiles {
            for _ in 0..p.normals() {
                normal(&mut design);
            }
        }
        Ok(Sampler { random_scalars, normals: zi, uniforms: ui, design, scalars, pairs, profiles })
    }

    /// Standard normals one sample draws.
    pub fn normals(&self) -> usize {
        self.normals
    }

    /// Uniforms one sample draws.
    pub fn uniforms(&self) -> usize {
        self.uniforms
    }

    /// Coordinates of a design (the random quantities of a sample).
    pub fn dimension_count(&self) -> usize {
        self.design.len()
    }

    /// (group, part) of each design coordinate, in design order: groups name the inputs as
    /// they were given (a pair is `"A1,B1"`, a profile its name), parts the coordinate
    /// (`"A1"`, `"depths1:offset"`, `"depths1[3]"`).
    pub fn dimensions(&self, names: &[&str], profile_names: &[&str]) -> Vec<(String, String)> {
        let mut dims = Vec::with_capacity(self.design.len());
        for &k in &self.random_scalars {
            dims.push((names[k].to_string(), names[k].to_string()));
        }
        for p in &self.pairs {
            let (a, b) = (names[p.a], names[p.b]);
            dims.push((format!("{a},{b}"), a.to_string()));
            dims.push((format!("{a},{b}"), b.to_string()));
        }
        for (p, name) in self.profiles.iter().zip(profile_names) {
            if p.offset_sd > 0.0 {
                dims.push((name.to_string(), format!("{name}:offset")));
            }
            for (j, _) in p.sd.iter().enumerate().filter(|(_, &s)| s > 0.0) {
                dims.push((name.to_string(), format!("{name}[{j}]")));
            }
        }
        dims
    }

    /// The value every sample has for input `k` when it is a constant (not drawn).
    pub fn constant(&self, k: usize) -> Option<&f64> {
        match &self.scalars[k] {
            Dist::Const(v) if !self.pairs.iter().any(|p| p.a == k || p.b == k) => Some(v),
            _ => None,
        }
    }

    /// A tile with the constants written (a full column each, never redrawn). Every buffer
    /// on cache lines: in 16-byte aligned `Vec`s most lane-group loads and stores of the tile
    /// split two lines.
    pub fn tile(&self) -> Tile {
        let mut inputs = LaneBuf::filled(0.0, MAX_IN * TILE);
        for (k, col) in inputs.chunks_exact_mut(TILE).enumerate().take(self.scalars.len()) {
            if let Some(&v) = self.constant(k) {
                col.fill(v);
            }
        }
        let profiles = self
            .profiles
            .iter()
            .map(|p| if p.is_const() { LaneBuf::from(&p.nominal()[..]) } else { LaneBuf::filled(0.0, p.mean.len() * TILE) })
            .collect();
        Tile { inputs, profiles }
    }

    /// Buffers for a tile's latent columns: (normals, uniforms), [`TILE`] values per column.
    pub fn latent_buffers(&self) -> (LaneBuf, LaneBuf) {
        (LaneBuf::filled(0.0, self.normals * TILE), LaneBuf::filled(0.0, self.uniforms * TILE))
    }

    /// Fills a tile's inputs from its latent columns: `z` holds [`Self::normals`] columns of
    /// [`TILE`] standard normals, `u` [`Self::uniforms`] columns of [`TILE`] uniforms in
    /// [0, 1). Column by column: random scalars in input order (a normal or a uniform each),
    /// pairs (two normals, correlated by the copula, then the pair's map), profiles (their
    /// [`ProfileSpec::normals`]). Constants take nothing.
    #[inline(always)]
    pub fn fill(&self, z: &[f64], u: &[f64], tile: &mut Tile) {
        // The next `k` columns of a draw buffer.
        fn take<'a>(buf: &'a [f64], at: &mut usize, k: usize) -> &'a [f64] {
            let cols = &buf[*at * TILE..(*at + k) * TILE];
            *at += k;
            cols
        }
        let inputs = &mut tile.inputs;
        let (mut zi, mut ui) = (0, 0);
        for &k in &self.random_scalars {
            let dst = &mut inputs[k * TILE..(k + 1) * TILE];
            let d = &self.scalars[k];
            if d.draws_normal() {
                d.from_normal_into(take(z, &mut zi, 1), dst);
            } else {
                d.quantile_into(take(u, &mut ui, 1), dst);
            }
        }
        for p in &self.pairs {
            let (z1, z2) = take(z, &mut zi, 2).split_at(TILE);
            let rho_c = (1.0 - p.rho * p.rho).max(0.0).sqrt();
            let mut z2c = [0.0; TILE];
            for ((c, &z1), &z2) in z2c.iter_mut().zip(z1).zip(z2) {
                *c = p.rho * z1 + rho_c * z2;
            }
            let (a, b) = two_columns(inputs, p.a, p.b);
            p.first.from_normal_into(z1, a);
            p.second.from_normal_into(&z2c, b);
            p.map_into(a, b);
        }
        for (spec, points) in self.profiles.iter().zip(tile.profiles.iter_mut()) {
            // constant profiles were filled by `tile`
            if !spec.is_const() {
                fill_profile(spec, take(z, &mut zi, spec.normals()), points);
            }
        }
    }

    /// Turns rows `design` of a design (row-major, [`Self::dimension_count`] uniforms in
    /// [0, 1] a row, at most [`TILE`] rows) into the latent columns [`Self::fill`] reads:
    /// each coordinate clamped into [[`U_MIN`], 1 - [`U_MIN`]], then Φ⁻¹ for the quantities
    /// drawn as normals. Lanes past the last row keep what they held.
    pub fn latent_from_uniforms(&self, design: &[f64], z: &mut [f64], u: &mut [f64]) {
        let d = self.design.len();
        if d == 0 {
            return;
        }
        let rows = design.len() / d;
        debug_assert!(rows <= TILE);
        for (k, &latent) in self.design.iter().enumerate() {
            let col = match latent {
                Latent::Normal(c) => &mut z[c * TILE..c * TILE + rows],
                Latent::Uniform(c) => &mut u[c * TILE..c * TILE + rows],
            };
            for (v, row) in col.iter_mut().zip(design.chunks_exact(d)) {
                *v = row[k].clamp(U_MIN, 1.0 - U_MIN);
            }
            if let Latent::Normal(_) = latent {
                phi_inv_in_place(col);
            }
        }
    }

    /// Maps rows `design` (as [`Self::latent_from_uniforms`]) to a tile's inputs, through the
    /// latent buffers `z`, `u` ([`Self::latent_buffers`]).
    pub fn map_uniforms(&self, design: &[f64], z: &mut [f64], u: &mut [f64], tile: &mut Tile) {
        self.latent_from_uniforms(design, z, u);
        self.fill(z, u, tile);
    }

    /// Checks a design: whole rows of [`Self::dimension_count`] coordinates in [0, 1].
    pub fn check_design(&self, design: &[f64]) -> Result<usize, StudyError> {
        let d = self.design.len();
        if d == 0 {
            return Err(StudyError::option("inputs", "a design needs at least one uncertain input"));
        }
        if !design.len().is_multiple_of(d) {
            return Err(StudyError::option("u", format!("must hold rows of {d} coordinates, got {} values", design.len())));
        }
        if let Some(v) = design.iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return Err(StudyError::option("u", format!("coordinates must lie in [0, 1], got {v}")));
        }
        Ok(design.len() / d)
    }

    /// The nominal sample: every input at its centre ([`Dist::center`], pairs mapped), and the
    /// profiles without their random parts.
    pub fn nominal(&self) -> ([f64; MAX_IN], Vec<Vec<f64>>) {
        let mut row = [0.0; MAX_IN];
        for (r, d) in row.iter_mut().zip(&self.scalars) {
            *r = d.center();
        }
        for p in &self.pairs {
            let (a, b) = p.map(p.first.center(), p.second.center());
            row[p.a] = a;
            row[p.b] = b;
        }
        (row, self.profiles.iter().map(ProfileSpec::nominal).collect())
    }
}

/// Fills a tile's profile from its normal columns `z` ([`TILE`] values each, in
/// [`ProfileSpec::normals`] order), point-major (`TILE` values per point, a column at a time).
#[inline(always)]
fn fill_profile(spec: &ProfileSpec, z: &[f64], points: &mut [f64]) {
    let w = spec.mean.len();
    if w == 0 {
        return; // nothing to fill (and rows of width 0 cannot be chunked)
    }
    let mut cols = z.chunks_exact(TILE);
    let offsets = if spec.offset_sd > 0.0 { cols.next() } else { None };
    let (offset_sd, clip) = (spec.offset_sd, spec.clip_zero);
    // One pass per point: (m + offset_sd z0) + s z, clipped; each variant a loop of its own
    // (three passes over the column had been a fifth of drawing a tile).
    let finish = |v: f64| if clip { v.max(0.0) } else { v };
    for ((col, &m), &s) in points.chunks_exact_mut(TILE).zip(&spec.mean).zip(&spec.sd) {
        let spread = if s > 0.0 { cols.next() } else { None };
        match (offsets, spread) {
            (Some(o), Some(z)) => {
                for ((v, &z0), &z) in col.iter_mut().zip(o).zip(z) {
                    *v = finish((m + offset_sd * z0) + s * z);
                }
            }
            (Some(o), None) => {
                for (v, &z0) in col.iter_mut().zip(o) {
                    *v = finish(m + offset_sd * z0);
                }
            }
            (None, Some(z)) => {
                for (v, &z) in col.iter_mut().zip(z) {
                    *v = finish((m + 0.0) + s * z);
                }
            }
            (None, None) => col.fill(finish(m + 0.0)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mc::dist::phi_inv;
    use crate::mc::spec::PairMap;

    /// A design's row maps to the inputs the copula and the maps give by hand.
    #[test]
    fn a_design_row_maps_through_the_inverse_cdfs_the_copula_and_the_maps() {
        let names = ["x", "y", "a", "b", "c"];
        let scalars = vec![
            Dist::Normal { mean: 1.0, sd: 2.0 },
            Dist::Uniform { lo: 10.0, hi: 20.0 },
            Dist::Const(0.0),
            Dist::Const(0.0),
            Dist::Const(7.0),
        ];
        let pairs = vec![PairSpec {
            a: 2,
            b: 3,
            first: Dist::Normal { mean: 2.0, sd: 0.1 },
            second: Dist::Normal { mean: 20.0, sd: 1.0 },
            rho: 0.5,
            map: PairMap::Barrier { mass: 1500.0, width: 1.7 },
        }];
        let s = Sampler::new(&names, &[], scalars, pairs.clone(), vec![]).unwrap();
        assert_eq!(s.dimension_count(), 4);
        let dims: Vec<String> = s.dimensions(&names, &[]).into_iter().map(|(g, p)| format!("{g}/{p}")).collect();
        assert_eq!(dims, ["x/x", "y/y", "a,b/a", "a,b/b"]);
        let row = [0.3, 0.25, 0.9, 0.0];
        let mut tile = s.tile();
        let (mut z, mut u) = s.latent_buffers();
        s.map_uniforms(&row, &mut z, &mut u, &mut tile);
        assert_eq!(tile.input(0)[0], 1.0 + 2.0 * phi_inv(0.3));
        assert_eq!(tile.input(1)[0], 12.5);
        let (z1, z2) = (phi_inv(0.9), phi_inv(U_MIN));
        let z2c = 0.5 * z1 + (1.0f64 - 0.25).sqrt() * z2;
        let (a, b) = pairs[0].map(2.0 + 0.1 * z1, 20.0 + z2c);
        assert_eq!((tile.input(2)[0], tile.input(3)[0]), (a, b));
        assert_eq!(tile.input(4)[0], 7.0);
        assert!(s.check_design(&[0.5, 0.5, 0.5]).is_err());
        assert!(s.check_design(&[0.5, 0.5, 1.5, 0.5]).is_err());
        assert_eq!(s.check_design(&[0.5; 8]), Ok(2));
    }
}
