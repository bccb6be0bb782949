//! Running a study: ranges of its blocks (the fused engine's random stream), designs of
//! uniforms (quasi-Monte Carlo and sensitivity designs, through the same map from latent draws
//! to inputs), and the first samples as raw columns.

use core::ops::Range;
use std::sync::Mutex;

use rayon::prelude::*;

use super::error::StudyError;
use super::prior::Scratch;
use super::sampling::TILE;
use super::study::Study;
use crate::stats::accum::{Accumulator, BlockSums};

/// Raw samples of a study: inputs by column, profiles row-major, outputs by column.
#[derive(Clone, Debug, Default)]
pub struct Samples {
    pub inputs: Vec<Vec<f64>>,
    pub profiles: Vec<Vec<f64>>,
    pub outputs: Vec<Vec<f64>>,
    pub status: Vec<u8>,
}

/// Tracked outputs of a design's samples (one column per tracked output) and their statuses.
#[derive(Clone, Debug, Default)]
pub struct Solved {
    pub outputs: Vec<Vec<f64>>,
    pub status: Vec<u8>,
}

impl Study {
    pub fn empty_accumulator(&self) -> Accumulator {
        Accumulator::new(self.shifts.clone(), self.ranges.clone(), self.bins)
    }

    /// [`per_worker`] with this study's accumulators and scratch.
    fn per_worker(&self, items: Range<u64>, work: impl Fn(u64, &mut Accumulator, &mut Scratch) + Sync) -> Option<Accumulator> {
        per_worker(
            items,
            || (self.empty_accumulator(), self.scratch()),
            work,
            |acc, a| {
                let _ = acc.merge(a); // same study, so merge cannot fail
            },
        )
    }

    fn run_block(&self, b: u64, acc: &mut Accumulator, sc: &mut Scratch) {
        // `run_tiles` lends the tile read-only; the block's partial sums are moved out meanwhile
        // (an empty BlockSums allocates nothing).
        let mut sums = core::mem::replace(&mut sc.sums, BlockSums::new(0));
        self.run_tiles(b, sc, false, |sc, m| {
            let t = &self.tracked;
            self.fold_tile(acc, &mut sums, &sc.status[..m], |c| &sc.outputs[t[c] * TILE..t[c] * TILE + m]);
        });
        acc.n += self.block_len(b) as u64;
        acc.end_block(&mut sums);
        sc.sums = sums;
    }

    /// Runs blocks `blocks` (clipped to the study) on the current rayon pool. Memory is one
    /// accumulator per worker, whatever the number of blocks.
    pub fn run(&self, blocks: Range<u64>) -> Accumulator {
        let mut blocks = blocks.start.min(self.n_blocks())..blocks.end.min(self.n_blocks());
        // Block 0 was solved by the pilot: its statistics are merged, not computed again
        // (merges are exact, so where it joins does not change the bits).
        let block0 = match &self.block0 {
            Some(acc) if blocks.start == 0 && blocks.end > 0 => {
                blocks.start = 1;
                Some(acc)
            }
            _ => None,
        };
        let Some(mut acc) = self.per_worker(blocks, |b, acc, sc| self.run_block(b, acc, sc)) else {
            return block0.cloned().unwrap_or_else(|| self.empty_accumulator());
        };
        if let Some(b0) = block0 {
            let _ = acc.merge(b0);
        }
        acc
    }

    /// Maps, solves and folds a design: `design` holds rows of
    /// [`super::sampling::Sampler::dimension_count`] uniforms in [0, 1] (row-major, in the
    /// order of [`Self::dimensions`]), which [`super::sampling::Sampler::map_uniforms`] turns
    /// into inputs. The rows are folded in blocks of `block_size` from the first row, a tile
    /// at a time, as the engine folds its blocks; blocks run in parallel on the current rayon
    /// pool. Memory is the design and one accumulator per worker.
    pub fn run_uniforms(&self, design: &[f64]) -> Result<Accumulator, StudyError> {
        let rows = self.prior.sampler.check_design(design)?;
        let d = self.prior.sampler.dimension_count();
        let bs = self.blocks.block_size;
        let blocks = rows.div_ceil(bs) as u64;
        let acc = self.per_worker(0..blocks, |b, acc, sc| {
            let start = b as usize * bs;
            let block = &design[start * d..rows.min(start + bs) * d];
            let mut sums = core::mem::replace(&mut sc.sums, BlockSums::new(0));
            for tile in block.chunks(TILE * d) {
                let m = tile.len() / d;
                self.design_tile(tile, sc);
                self.solve_tile(m, sc, false);
                let t = &self.tracked;
                self.fold_tile(acc, &mut sums, &sc.status[..m], |c| &sc.outputs[t[c] * TILE..t[c] * TILE + m]);
            }
            acc.n += (block.len() / d) as u64;
            acc.end_block(&mut sums);
            sc.sums = sums;
        });
        Ok(acc.unwrap_or_else(|| self.empty_accumulator()))
    }

    /// Maps and solves a design (as [`Self::run_uniforms`]) and returns each sample's tracked
    /// outputs and status, in row order: for the sensitivity designs, whose estimators need
    /// every sample. Tiles run in parallel on the current rayon pool.
    pub fn solve_uniforms(&self, design: &[f64]) -> Result<Solved, StudyError> {
        let rows = self.prior.sampler.check_design(design)?;
        let d = self.prior.sampler.dimension_count();
        // 16 tiles a task: few enough scratch buffers, enough tasks to balance
        const TASK: usize = 16 * TILE;
        let parts: Vec<Solved> = design
            .par_chunks(TASK * d)
            .map(|task| {
                let mut sc = self.scratch();
                let mut part = Solved {
                    outputs: vec![Vec::with_capacity(task.len() / d); self.tracked.len()],
                    status: Vec::with_capacity(task.len() / d),
                };
                for tile in task.chunks(TILE * d) {
                    let m = tile.len() / d;
                    self.design_tile(tile, &mut sc);
                    self.solve_tile(m, &mut sc, false);
                    for (col, &t) in part.outputs.iter_mut().zip(&self.tracked) {
                        col.extend_from_slice(&sc.outputs[t * TILE..t * TILE + m]);
                    }
                    part.status.extend_from_slice(&sc.status[..m]);
                }
                part
            })
            .collect();
        let mut all = Solved { outputs: vec![Vec::with_capacity(rows); self.tracked.len()], status: Vec::with_capacity(rows) };
        for p in parts {
            for (col, c) in all.outputs.iter_mut().zip(p.outputs) {
                col.extend(c);
            }
            all.status.extend(p.status);
        }
        Ok(all)
    }

    /// The first `k` samples of the study (the same draws the run makes), inputs and outputs.
    pub fn samples(&self, k: usize) -> Samples {
        let k = k.min(self.blocks.n as usize);
        let n_in = self.prior.model.input_names().len();
        let n_out = self.prior.model.output_names().len();
        let specs = self.profiles();
        let mut s = Samples {
            inputs: vec![Vec::with_capacity(k); n_in],
            profiles: vec![Vec::new(); specs.len()],
            outputs: vec![Vec::with_capacity(k); n_out],
            status: Vec::with_capacity(k),
        };
        let mut sc = self.scratch();
        let mut b = 0;
        while s.status.len() < k {
            self.run_tiles(b, &mut sc, true, |sc, m| {
                for j in 0..m.min(k - s.status.len()) {
                    for (i, col) in s.inputs.iter_mut().enumerate() {
                        col.push(sc.tile.inputs[i * TILE + j]); // constants too: `Sampler::tile` wrote them
                    }
                    for ((col, spec), p) in s.profiles.iter_mut().zip(specs).zip(&sc.tile.profiles) {
                        if spec.is_const() {
                            col.extend_from_slice(p);
                        } else {
                            col.extend(p.iter().skip(j).step_by(TILE)); // point-major in the tile
                        }
                    }
                    for (o, col) in s.outputs.iter_mut().enumerate() {
                        col.push(sc.outputs[o * TILE + j]);
                    }
                    s.status.push(sc.status[j]);
                }
            });
            b += 1;
        }
        s
    }
}

/// Runs `work(i, acc, scratch)` for every `i` in `items` on the current rayon pool, with one
/// accumulator and scratch per worker thread (made by `init`), whichever items it takes;
/// returns the sum of the workers' accumulators (or None when no item ran). Items are handed
/// out one by one, so a thread slowed by the VM's neighbours gets fewer of them. (rayon's fold
/// made a fresh accumulator, bins × outputs × 8 bytes, per piece, so its pieces had to be few
/// and large, and the last one ran alone.) Merges must be exact, so that which thread ran
/// which item does not change the bits.
pub(crate) fn per_worker<A: Send, S: Send>(
    items: Range<u64>,
    init: impl Fn() -> (A, S) + Sync,
    work: impl Fn(u64, &mut A, &mut S) + Sync,
    merge: impl Fn(&mut A, &A),
) -> Option<A> {
    let slots: Vec<Mutex<Option<(A, S)>>> = (0..rayon::current_num_threads().max(1)).map(|_| Mutex::new(None)).collect();
    items.into_par_iter().for_each(|i| {
        let slot = &slots[rayon::current_thread_index().unwrap_or(0) % slots.len()];
        let mut slot = slot.lock().unwrap_or_else(|e| e.into_inner());
        let (acc, sc) = slot.get_or_insert_with(&init);
        work(i, acc, sc);
    });
    // The first worker's accumulator is the sum the others join: no fresh one (bins ×
    // outputs × 8 bytes to zero) and merge pass (with the same change in `run_local`, a
    // one-sample `mc.run` went from 0.84 to 0.43 ms).
    let mut parts = slots.into_iter().filter_map(|s| s.into_inner().unwrap_or_else(|e| e.into_inner()).map(|(a, _)| a));
    let mut acc = parts.next()?;
    for a in parts {
        merge(&mut acc, &a);
    }
    Some(acc)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::status::Status;
    use crate::mc::dist::Dist;
    use crate::mc::spec::Model;
    use crate::mc::study::PILOT_KEEP_MAX;
    use crate::mc::{Blocks, Prior};
    use crate::physics::energy::{Contact, EnergyInput};

    /// An energy-method study whose block 0 has a ragged last tile and rejected samples
    /// (negative energies are invalid inputs).
    fn energy_study(n: u64, block_size: usize) -> Study {
        let scalars = EnergyInput::NAMES
            .iter()
            .map(|&name| match name {
                "m1" => Dist::Normal { mean: 1500.0, sd: 50.0 },
                "m2" => Dist::Const(1200.0),
                "k1" | "k2" => Dist::Const(1.3),
                "x1" | "x2" => Dist::Const(0.2),
                "y1" | "y2" => Dist::Const(2.0),
                "theta" => Dist::Normal { mean: -2.5, sd: 0.1 },
                "energy" => Dist::Normal { mean: 5e4, sd: 4e4 },
                "theta_e" => Dist::Uniform { lo: 0.1, hi: 0.5 },
                "e" => Dist::Const(0.1),
                "known_v1" | "known_v2" => Dist::Const(f64::NAN),
                _ => Dist::Const(0.0),
            })
            .collect();
        let mut accept = [false; Status::ALL.len()];
        accept[Status::Ok as usize] = true;
        let tracked = (0..6).collect();
        let prior = Prior::new(Model::Energy(Contact::Pinned), scalars, vec![], vec![]).unwrap();
        Study::new(prior, Blocks::new(7, n, block_size).unwrap(), tracked, accept, accept, 512).unwrap()
    }

    /// The statistics the pilot's solves give block 0 are those a run would compute: the same
    /// bits, alone and merged with the other blocks.
    #[test]
    fn the_pilots_block_0_is_the_block_a_run_computes() {
        let study = energy_study(5_000, 1000);
        assert!(study.block0.is_some());
        let mut recomputed = study.clone();
        recomputed.block0 = None;
        let alone = study.run(0..1);
        assert!(alone.status_counts[Status::InvalidInput as usize] > 0, "the study rejects some samples");
        assert_eq!(alone.to_bytes(), recomputed.run(0..1).to_bytes());
        assert_eq!(study.run(0..5).to_bytes(), recomputed.run(0..5).to_bytes());
        let mut chunked = study.run(1..3);
        chunked.merge(&study.run(0..1)).unwrap();
        chunked.merge(&study.run(3..5)).unwrap();
        assert_eq!(chunked.to_bytes(), recomputed.run(0..5).to_bytes());
        // an empty range (or one past the end) is the empty accumulator, which merges as nothing
        let none = study.run(5..9);
        assert_eq!(none.to_bytes(), study.empty_accumulator().to_bytes());
        chunked.merge(&none).unwrap();
        assert_eq!(chunked.to_bytes(), recomputed.run(0..5).to_bytes());
    }

    /// A block too large to keep is solved again by the run.
    #[test]
    fn a_large_pilot_block_is_not_kept() {
        let n = PILOT_KEEP_MAX / 6 + 1;
        let study = energy_study(n as u64, n);
        assert!(study.block0.is_none());
        assert_eq!(study.run(0..1).n, n as u64);
    }

    /// The run's status counts and accepted values are those of a sample-by-sample count:
    /// over 3000 samples (more than 255 of one code, so the byte counters' chunks are
    /// exercised), with two accepted codes.
    #[test]
    fn statuses_are_counted_and_accepted_sample_by_sample() {
        let mut study = energy_study(1_000, 1000);
        study.accept[Status::NegativeSpeed as usize] = true;
        let mut st = 11u64;
        let status: Vec<u8> = (0..3000)
            .map(|i| {
                st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                if i < 1000 {
                    Status::Ok as u8
                } else {
                    (st >> 61) as u8
                }
            })
            .collect();
        let mut acc = study.empty_accumulator();
        acc.count_statuses(&status);
        let mut expected = [0u64; Status::ALL.len()];
        for &s in &status {
            expected[s as usize] += 1;
        }
        assert_eq!(acc.status_counts, expected);
        let mut accepted = vec![true; status.len()];
        study.accepted_into(&status, &mut accepted);
        let expected: Vec<bool> = status.iter().map(|&s| s == Status::Ok as u8 || s == Status::NegativeSpeed as u8).collect();
        assert_eq!(accepted, expected);
    }
}
