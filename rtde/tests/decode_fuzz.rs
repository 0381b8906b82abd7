//! The RTDE decoders under a seeded mutation fuzzer on the stable toolchain, run by CI: the
//! properties of the libFuzzer target (`support/decode_properties.rs`) over the fuzz seeds and
//! a fixed number of their mutations (bytes flipped, inserted, deleted, duplicated, spliced
//! from another seed) and of random byte strings. Not coverage-guided like libFuzzer
//! (`fuzz/`, nightly): a bounded, repeatable sweep that every CI run makes.

#[path = "support/decode_properties.rs"]
mod decode_properties;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Inputs per run: about a second in the test profile on the 2-core VM.
const INPUTS: usize = 1_000_000;

fn seeds() -> Vec<Vec<u8>> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/seeds");
    let mut seeds: Vec<Vec<u8>> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    seeds.sort();
    assert!(seeds.len() >= 4, "the fuzz seeds are missing");
    seeds
}

/// One mutation of `input`, `other` the splice source.
fn mutate(rng: &mut ChaCha8Rng, input: &mut Vec<u8>, other: &[u8]) {
    match rng.random_range(0..6) {
        0 if !input.is_empty() => {
            let i = rng.random_range(0..input.len());
            input[i] ^= 1 << rng.random_range(0..8);
        }
        1 if !input.is_empty() => {
            let i = rng.random_range(0..input.len());
            input[i] = rng.random();
        }
        2 => {
            let i = rng.random_range(0..=input.len());
            input.insert(i, rng.random());
        }
        3 if !input.is_empty() => {
            let i = rng.random_range(0..input.len());
            input.remove(i);
        }
        4 if !input.is_empty() => {
            // A run of bytes duplicated in place (a repeated package, a stuttering read).
            let a = rng.random_range(0..input.len());
            let b = rng.random_range(a..=input.len().min(a + 16));
            let run: Vec<u8> = input[a..b].to_vec();
            let at = rng.random_range(0..=input.len());
            input.splice(at..at, run);
        }
        _ if !other.is_empty() => {
            // Another seed's bytes spliced in (two packages of different kinds, back to back).
            let a = rng.random_range(0..other.len());
            let b = rng.random_range(a..=other.len());
            let at = rng.random_range(0..=input.len());
            input.splice(at..at, other[a..b].iter().copied());
        }
        _ => {}
    }
}

#[test]
fn the_decoders_keep_their_properties_under_seeded_mutations() {
    let seeds = seeds();
    for s in &seeds {
        assert!(decode_properties::check(s) > 0, "a seed decodes");
    }
    let mut decoded = 0;
    let mut rng = ChaCha8Rng::seed_from_u64(0x7274_6465);
    for k in 0..INPUTS {
        let mut input = if k % 10 == 9 {
            // A random byte string now and then: no seed's structure at all.
            let n = rng.random_range(0..64);
            (0..n).map(|_| rng.random()).collect()
        } else {
            seeds[rng.random_range(0..seeds.len())].clone()
        };
        let other = &seeds[rng.random_range(0..seeds.len())];
        for _ in 0..rng.random_range(1..6) {
            mutate(&mut rng, &mut input, other);
        }
        decoded += decode_properties::check(&input);
    }
    eprintln!("{decoded} packages decoded from {INPUTS} inputs");
    // The mutations must reach the decoders, not stop at the framing.
    assert!(
        decoded > INPUTS / 10,
        "{decoded} packages decoded of {INPUTS} inputs"
    );
}
