//! The prior of a study or a reconstruction: a model with distributions on its inputs,
//! validated, and how a tile of its samples is drawn and solved. A forward study adds the run
//! (blocks, statistics); a reconstruction problem adds the evidence. [`Blocks`] is how a run
//! splits its samples and keys their random streams.

use super::dist::Dist;
use super::error::StudyError;
use super::rng::{normals_into, splitmix64, uniforms_generic, LaneRng};
use super::sampling::{Sampler, Tile, TILE};
use super::spec::{bes, Model, PairSpec, ProfileSpec, MAX_IN, MAX_OUT};
use crate::batch;
use crate::kernel::status::Status;
use crate::kernel::{Col, Kernel, PointCol};
use crate::physics::crash3::{self, Crash3Input, ProfileCols, Profiles};
use crate::physics::energy::{self, EnergyInput, EnergyOutput};
use crate::physics::momentum::{self, MomentumInput, MomentumOutput};
use crate::simd::lanes::LaneBuf;
use crate::simd::{isa, with_isa};
use crate::stats::accum::BlockSums;

/// A model and the distributions of its inputs.
#[derive(Clone, Debug)]
pub struct Prior {
    pub model: Model,
    /// the sampled inputs: distributions, pairs, profiles, and the map from draws to inputs
    pub sampler: Sampler,
}

/// Reusable per-thread buffers.
pub struct Scratch {
    pub(crate) sums: BlockSums,
    /// a tile's inputs and profiles
    pub tile: Tile,
    /// a tile's outputs, output-major (`TILE` values each)
    pub outputs: LaneBuf,
    pub status: [u8; TILE],
    /// the tile's latent draws: [`TILE`] standard normals (uniforms) per column, one column
    /// per draw of a sample in [`Sampler::fill`]'s order
    pub z: LaneBuf,
    pub u: LaneBuf,
}

/// Draws a whole tile of `sampler`'s inputs from `rng`: all its normals into `z`, then all its
/// uniforms into `u`, mapped to inputs by [`Sampler::fill`].
pub(crate) fn draw_tile(sampler: &Sampler, rng: &mut LaneRng, z: &mut LaneBuf, u: &mut LaneBuf, tile: &mut Tile) {
    let isa = isa();
    normals_into(isa, rng, z);
    with_isa!(isa; sampler: &Sampler = sampler, rng: &mut LaneRng = rng, z: &LaneBuf = z, u: &mut LaneBuf = u, tile: &mut Tile = tile => {
        // this body is compiled for the ISA: the fill inlines into it
        uniforms_generic(rng, u);
        sampler.fill(z, u, tile)
    })
}

impl Prior {
    /// Validates the distributions against the model (errors name the input).
    pub fn new(model: Model, scalars: Vec<Dist>, pairs: Vec<PairSpec>, profiles: Vec<ProfileSpec>) -> Result<Prior, StudyError> {
        let sampler = Sampler::new(model.input_names(), model.profile_names(), scalars, pairs, profiles)?;
        Ok(Prior { model, sampler })
    }

    /// Buffers for one thread's tiles, with block sums of `tracked` outputs.
    pub fn scratch(&self, tracked: usize) -> Scratch {
        let (z, u) = self.sampler.latent_buffers();
        Scratch {
            sums: BlockSums::new(tracked),
            tile: self.sampler.tile(),
            outputs: LaneBuf::filled(f64::NAN, MAX_OUT * TILE),
            status: [0; TILE],
            z,
            u,
        }
    }

    /// Draws a whole tile from `rng`: all its normals, then all its uniforms, mapped to
    /// inputs by [`Sampler::fill`].
    pub(crate) fn sample_tile(&self, rng: &mut LaneRng, sc: &mut Scratch) {
        draw_tile(&self.sampler, rng, &mut sc.z, &mut sc.u, &mut sc.tile)
    }

    /// Which output columns a tile solve must write for `outputs` (indices into
    /// [`Model::output_names`]) to be right: those, and for crash3 the crush energies the
    /// barrier equivalent speeds are computed from.
    pub fn stored(&self, outputs: impl IntoIterator<Item = usize>) -> Vec<bool> {
        let mut stored = vec![false; self.model.output_names().len()];
        for k in outputs {
            if let Some(s) = stored.get_mut(k) {
                *s = true;
            }
        }
        if let Model::Crash3 { .. } = self.model {
            (stored[0], stored[1]) = (true, true); // energy1, energy2
        }
        stored
    }

    /// Input columns of the first `m` samples of a tile. Constants too are full columns
    /// (filled by [`Sampler::tile`]): one kind of column, so the lane kernels load every input
    /// the same way, with no branch per column on its kind.
    fn tile_columns<'a, const N: usize>(&'a self, inputs: &'a [f64], m: usize) -> [Col<'a>; N] {
        core::array::from_fn(|k| Col::per_sample(&inputs[k * TILE..k * TILE + m]))
    }

    /// Solves the first `m` samples of a tile into `sc.outputs` and `sc.status` (what
    /// [`Self::solve`] gives sample by sample, bit for bit): the output columns `stored`
    /// picks (the others are solved but not written).
    pub fn solve_tile(&self, m: usize, sc: &mut Scratch, stored: impl Fn(usize) -> bool) {
        fn run<const O: usize, K: Kernel<O>>(kernel: K, m: usize, outputs: &mut [f64], status: &mut [u8], stored: impl Fn(usize) -> bool) {
            let mut it = outputs.chunks_exact_mut(TILE).enumerate();
            // An empty column is skipped by the driver.
            let cols: [&mut [f64]; O] =
                core::array::from_fn(|_| it.next().map_or(&mut [][..], |(k, c)| if stored(k) { &mut c[..m] } else { &mut [][..] }));
            batch::run_serial_into(cols, &mut status[..m], &kernel);
        }
        let (inputs, outputs, status) = (&sc.tile.inputs, &mut sc.outputs, &mut sc.status);
        match self.model {
            Model::Momentum(mode) => {
                let cols = self.tile_columns::<{ MomentumInput::LEN }>(inputs, m);
                run(momentum::kernel(&cols, mode), m, outputs, status, stored);
            }
            Model::Energy(contact) => {
                let cols = self.tile_columns::<{ EnergyInput::LEN }>(inputs, m);
                run(energy::kernel(&cols, contact), m, outputs, status, stored);
            }
            Model::Crash3 { face1, face2 } => {
                let cols = self.tile_columns::<{ Crash3Input::LEN }>(inputs, m);
                let p = &sc.tile.profiles;
                let specs = &self.sampler.profiles;
                let prof_col = |k: usize| {
                    let width = specs[k].mean.len();
                    if specs[k].is_const() {
                        PointCol::Const(&p[k])
                    } else {
                        PointCol::Points { data: &p[k], width, stride: TILE }
                    }
                };
                let prof = ProfileCols {
                    depths1: prof_col(0),
                    positions1: prof_col(1),
                    face1,
                    depths2: prof_col(2),
                    positions2: prof_col(3),
                    face2,
                };
                run(crash3::kernel(&cols, &prof), m, outputs, status, stored);
                // barrier equivalent speeds from each vehicle's own crush energy, as `solve`:
                // energy1, energy2 are the first outputs, m1, m2 the first inputs
                let (e, speeds) = outputs.split_at_mut(crash3::OUTPUT_LEN * TILE);
                // in vector lanes (a divide and a square root each; baseline code ran them two
                // at a time, 4.5% of a study in `perf`)
                with_isa!(isa(); e: &[f64] = e, inputs: &[f64] = inputs, speeds: &mut [f64] = speeds, m: usize = m => {
                    for v in 0..2 {
                        let (energy, mass) = (&e[v * TILE..v * TILE + m], &inputs[v * TILE..v * TILE + m]);
                        for ((b, &e), &m) in speeds[v * TILE..].iter_mut().zip(energy).zip(mass) {
                            *b = bes(e, m);
                        }
                    }
                });
            }
        }
    }

    /// Solves one sample into `out` (all output columns of the model).
    #[inline]
    pub(crate) fn solve(&self, row: &[f64; MAX_IN], profiles: &[Vec<f64>], out: &mut [f64; MAX_OUT]) -> Status {
        match self.model {
            Model::Momentum(mode) => {
                let mut a = [0.0; MomentumInput::LEN];
                a.copy_from_slice(&row[..MomentumInput::LEN]);
                let (o, s) = momentum::solve(&MomentumInput::from_array(&a), mode);
                out[..MomentumOutput::LEN].copy_from_slice(&o.to_array());
                s
            }
            Model::Energy(contact) => {
                let mut a = [0.0; EnergyInput::LEN];
                a.copy_from_slice(&row[..EnergyInput::LEN]);
                let (o, s) = energy::solve(&EnergyInput::from_array(&a), contact);
                out[..EnergyOutput::LEN].copy_from_slice(&o.to_array());
                s
            }
            Model::Crash3 { face1, face2 } => {
                let inp = Crash3Input::from_array(row);
                let prof = Profiles {
                    depths1: &profiles[0],
                    positions1: &profiles[1],
                    face1,
                    depths2: &profiles[2],
                    positions2: &profiles[3],
                    face2,
                };
                let (o, s) = crash3::solve(&inp, &prof);
                out[..crash3::OUTPUT_LEN].copy_from_slice(&o);
                // barrier equivalent speeds from each vehicle's own crush energy
                out[crash3::OUTPUT_LEN] = bes(o[0], inp.m1);
                out[crash3::OUTPUT_LEN + 1] = bes(o[1], inp.m2);
                s
            }
        }
    }
}

/// How a run of `n` samples is split into blocks of `block_size`: block `b` draws from a
/// generator keyed by (seed, b) only, so a run is the same for any split of its blocks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Blocks {
    pub seed: u64,
    pub n: u64,
    pub block_size: usize,
}

impl Blocks {
    pub fn new(seed: u64, n: u64, block_size: usize) -> Result<Blocks, StudyError> {
        if block_size == 0 {
            return Err(StudyError::option("block_size", "must be > 0"));
        }
        Ok(Blocks { seed, n, block_size })
    }

    pub fn n_blocks(&self) -> u64 {
        self.n.div_ceil(self.block_size as u64)
    }

    pub fn block_len(&self, b: u64) -> usize {
        let start = b * self.block_size as u64;
        (self.n.saturating_sub(start)).min(self.block_size as u64) as usize
    }

    /// The random stream of block `b`: a function of (seed, b) only.
    pub fn stream(&self, b: u64) -> LaneRng {
        LaneRng::new(splitmix64(splitmix64(self.seed) ^ b))
    }
}
