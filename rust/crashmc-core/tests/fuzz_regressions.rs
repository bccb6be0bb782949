//! Replays every input the cargo-fuzz targets kept (rust/fuzz/regressions/<target>/, written
//! by rust/fuzz/run.sh) through the same §10 contract checks, plus a few fixed byte patterns,
//! so that a crash once found stays fixed without nightly or libFuzzer.

use crashmc_core::contract;
use std::path::Path;

type Target = fn(&[u8]);

const TARGETS: [(&str, Target); 6] = [
    ("momentum", contract::momentum),
    ("energy", contract::energy),
    ("nondimensional", contract::nondimensional),
    ("crush", contract::crush),
    ("crash3", contract::crash3),
    ("accumulator", contract::accumulator),
];

#[test]
fn kept_fuzz_inputs_keep_the_contract() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/regressions");
    let mut replayed = 0;
    for (name, target) in TARGETS {
        let Ok(dir) = std::fs::read_dir(root.join(name)) else { continue };
        for entry in dir.flatten() {
            if entry.file_name().to_string_lossy().starts_with('.') {
                continue;
            }
            let data = std::fs::read(entry.path()).expect("readable regression input");
            target(&data);
            replayed += 1;
        }
    }
    eprintln!("replayed {replayed} kept fuzz inputs");
}

#[test]
fn fixed_byte_patterns_keep_the_contract() {
    // Empty (all zeros), all ones (NaN payloads), 0x7f.. (huge finite), 0x80 (-0.0), counting.
    let patterns: Vec<Vec<u8>> = vec![
        vec![],
        vec![0xff; 600],
        vec![0x7f; 600],
        [0u8, 0, 0, 0, 0, 0, 0, 0x80].repeat(75),
        (0..600).map(|i| i as u8).collect(),
        (0..600).map(|i| (i * 37 % 251) as u8).collect(),
    ];
    for (_, target) in TARGETS {
        for p in &patterns {
            target(p);
        }
    }
}

#[test]
fn an_encoded_accumulator_survives_the_accumulator_target() {
    use crashmc_core::stats::accum::{Accumulator, BlockSums};
    let mut acc = Accumulator::new(vec![1.0], vec![(0.0, 2.0)], 16);
    let mut sums = BlockSums::new(1);
    acc.push_tile(0, &[0.5, 1.5, 3.0, -1.0], &[true; 4], &mut sums);
    acc.end_block(&mut sums);
    acc.n = 4;
    acc.status_counts[0] = 4;
    let bytes = acc.to_bytes();
    contract::accumulator(&bytes);
    let back = Accumulator::from_bytes(&bytes).expect("a valid encoding");
    assert_eq!((back.mean(0), back.std(0), back.quantile(0, 0.5)), (acc.mean(0), acc.std(0), acc.quantile(0, 0.5)));
    // One flipped histogram count breaks the count invariant: rejected, not trusted.
    let mut bad = bytes.clone();
    let last = bad.len() - 8;
    bad[last] ^= 1;
    assert!(Accumulator::from_bytes(&bad).is_err());
}
