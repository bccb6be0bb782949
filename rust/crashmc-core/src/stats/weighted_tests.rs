//! Tests of the weighted accumulator: quantization, folding on every instruction set, merging
//! and bytes.

use super::*;

fn lcg(st: &mut u64) -> f64 {
    *st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*st >> 11) as f64 / (1u64 << 53) as f64
}

/// Weighted statistics against a direct computation with the same quantized weights: the
/// weight total, ESS, mean, std, the bins (exactly) and the quantiles; on every
/// instruction set, in calls of odd lengths; a merge of two halves gives the same bits.
#[test]
fn weighted_statistics_match_a_direct_computation() {
    let (lo, hi, bins) = (-4.0, 6.0, 256);
    let mut st = 3u64;
    let n = 20_000;
    let values: Vec<f64> = (0..n).map(|i| if i % 97 == 5 { f64::NAN } else { -5.0 + 12.0 * lcg(&mut st) }).collect();
    let log_w: Vec<f64> = (0..n).map(|i| if i % 31 == 7 { f64::NEG_INFINITY } else { -3.0 * lcg(&mut st) }).collect();
    let (mut wq, mut wf) = (vec![0; n], vec![0.0; n]);
    assert_eq!(quantize_all(&log_w, 0.0, &mut wq, &mut wf), 0);
    assert!(wq.iter().zip(&wf).all(|(&q, &f)| f == q as f64 * WEIGHT_UNIT));
    let fold = |isa: Isa, range: core::ops::Range<usize>, len: usize| {
        let mut acc = WeightedAccumulator::new(vec![1.0], vec![(lo, hi)], bins);
        let mut sums = WeightedBlockSums::new(1);
        let mut start = range.start;
        while start < range.end {
            let e = (start + len).min(range.end);
            acc.push_weights(&wq[start..e], &wf[start..e], 0, &mut sums);
            acc.push_column_isa(isa, 0, &values[start..e], &wq[start..e], &wf[start..e], &mut sums);
            acc.n += (e - start) as u64;
            acc.status_counts[0] += (e - start) as u64;
            start = e;
        }
        acc.end_block(&mut sums);
        acc
    };
    let ok: Vec<usize> = (0..n).filter(|&i| values[i].is_finite() && wq[i] > 0).collect();
    let wsum: f64 = ok.iter().map(|&i| wf[i]).sum();
    let mean = ok.iter().map(|&i| wf[i] * values[i]).sum::<f64>() / wsum;
    let var = ok.iter().map(|&i| wf[i] * (values[i] - mean).powi(2)).sum::<f64>() / wsum;
    let mut expected = vec![0u128; bins];
    for &i in &ok {
        let p = (values[i] - lo) * (bins as f64 / (hi - lo));
        if (0.0..bins as f64).contains(&p) {
            expected[p.floor() as usize] += u128::from(wq[i]);
        }
    }
    let reference = fold(Isa::Baseline, 0..n, 256).to_bytes();
    for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
        for len in [125, 517] {
            let acc = fold(isa, 0..n, len);
            assert!(acc.columns[0].hist() == expected, "{isa:?} {len}: bins differ");
            let mut flushed = acc.clone();
            flushed.flush();
            assert_eq!(flushed.to_bytes(), acc.to_bytes(), "a flush changes no statistic");
            assert_eq!(acc.total, wq.iter().map(|&q| u128::from(q)).sum::<u128>());
            assert!((acc.mean(0) - mean).abs() < 1e-12, "{} {mean}", acc.mean(0));
            assert!((acc.std(0) - var.sqrt()).abs() < 1e-12);
            let s2: f64 = wf.iter().map(|w| w * w).sum();
            assert!((acc.ess() - acc.weight_sum().powi(2) / s2).abs() < 1e-6);
            // the weighted median within one bin of the sorted-sample median
            let mut sorted: Vec<(f64, f64)> = ok.iter().map(|&i| (values[i], wf[i])).collect();
            sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
            let half = 0.5 * wsum;
            let (mut c, mut med) = (0.0, f64::NAN);
            for (x, w) in sorted {
                c += w;
                if c >= half {
                    med = x;
                    break;
                }
            }
            assert!((acc.quantile(0, 0.5) - med).abs() < 2.0 * (hi - lo) / bins as f64);
            assert!((acc.cdf(0, acc.quantile(0, 0.3)) - 0.3).abs() < 1e-9);
            let mut halves = fold(isa, n / 3..n, len);
            halves.merge(&fold(isa, 0..n / 3, len)).unwrap();
            // block boundaries differ, so the f64 lanes do: compare what is exact
            assert_eq!((halves.total, halves.columns[0].hist()), (acc.total, acc.columns[0].hist()));
        }
        assert_eq!(fold(isa, 0..n, 256).to_bytes(), reference, "{isa:?}: the same bits as the baseline");
    }
    let acc = fold(Isa::Baseline, 0..n, 256);
    assert_eq!(WeightedAccumulator::from_bytes(&acc.to_bytes()).map(|a| a.to_bytes()), Ok(acc.to_bytes()));
    let mut damaged = acc.to_bytes();
    damaged[8] ^= 1; // n no longer the sum of the status counts
    assert!(WeightedAccumulator::from_bytes(&damaged).is_err());
    assert!(WeightedAccumulator::from_bytes(&damaged[..damaged.len() - 1]).is_err());
}

/// More samples of the largest weight than a u64 bin holds (5·10⁶ × (2^42 - 1) > 2^64):
/// the flushes keep every sum exact, in pushes and in merges.
#[test]
fn bins_flush_before_they_overflow() {
    let m = 5_000_000u64;
    let fold = |count: u64| {
        let mut acc = WeightedAccumulator::new(vec![0.0], vec![(-1.0, 1.0)], 16);
        let mut sums = WeightedBlockSums::new(1);
        let (wq, wf, x) = (vec![QUANTIZED_MAX; 1000], vec![QUANTIZED_MAX as f64 * WEIGHT_UNIT; 1000], vec![0.01; 1000]);
        for _ in 0..count / 1000 {
            acc.push_weights(&wq, &wf, 0, &mut sums);
            acc.push_column(0, &x, &wq, &wf, &mut sums);
        }
        acc.end_block(&mut sums);
        acc
    };
    let expected = |count: u64| u128::from(count) * u128::from(QUANTIZED_MAX);
    let whole = fold(m);
    assert_eq!((whole.total, whole.columns[0].total()), (expected(m), expected(m)));
    let mut merged = fold(3_000_000);
    merged.merge(&fold(2_000_000)).unwrap();
    merged.merge(&fold(3_000_000)).unwrap();
    assert_eq!(merged.columns[0].total(), expected(8_000_000));
    assert_eq!(merged.columns[0].hist()[8], expected(8_000_000));
}

#[test]
fn quantized_weights_round_and_clamp() {
    let q = |x: f64| {
        let (q, f, c) = quantize(x);
        assert_eq!(f, q as f64 * WEIGHT_UNIT);
        (q, c)
    };
    assert_eq!(q(0.0), (1 << WEIGHT_BITS, false));
    assert_eq!(q(f64::NEG_INFINITY), (0, false));
    assert_eq!(q(f64::NAN), (0, false));
    assert_eq!(q(-1e3), (0, false));
    assert_eq!(q(20.0), (QUANTIZED_MAX, true));
    assert_eq!(q(f64::INFINITY), (QUANTIZED_MAX, true));
    // within half a unit of the exact weight, over the range that quantizes to nonzero
    let mut st = 5u64;
    for _ in 0..100_000 {
        let x = -30.0 + 38.0 * lcg(&mut st);
        let (v, c) = q(x);
        let exact = x.exp() / WEIGHT_UNIT;
        if !c {
            assert!((v as f64 - exact).abs() <= 0.5 + 1e-15 * exact, "{x}: {v} against {exact}");
        }
    }
}
