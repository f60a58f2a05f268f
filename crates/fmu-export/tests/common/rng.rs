//! The source of the random call sequences: a tape of words that proptest draws, each
//! sequence reading its choices from one tape (a word past the tape's end reads as 0). When a
//! sequence fails, proptest shrinks its tape (fewer words, smaller words: a shorter sequence
//! of simpler calls) and reports the smallest tape that still fails. The tapes are drawn from
//! a fixed seed, so every run checks the same sequences.

use proptest::collection::vec;
use proptest::prelude::any;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

pub struct Rng<'a> {
    tape: &'a [u64],
    at: usize,
}

impl Rng<'_> {
    pub fn exhausted(&self) -> bool {
        self.at >= self.tape.len()
    }

    pub fn next(&mut self) -> u64 {
        let word = self.tape.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        word
    }

    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    /// NaN, infinities, huge and tiny numbers one time in three, else a plain number.
    pub fn wild(&mut self) -> f64 {
        const WILD: [f64; 9] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, 0.0, -1.0, 1e-300, 5e-324];
        match self.below(3) {
            0 => WILD[self.below(WILD.len() as u64) as usize],
            _ => (self.below(2000) as f64 - 500.0) * 0.7,
        }
    }
}

/// Runs `sequence` on `cases` tapes of `words` words (a range: shrinking may shorten a tape
/// to its start); a sequence fails by panicking, and the smallest failing tape proptest
/// finds is reported.
pub fn for_each_tape(cases: u32, words: std::ops::RangeInclusive<usize>, sequence: impl Fn(&mut Rng)) {
    let config = Config { cases, failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let result = runner.run(&vec(any::<u64>(), words), |tape| {
        sequence(&mut Rng { tape: &tape, at: 0 });
        Ok(())
    });
    if let Err(failure) = result {
        panic!("{failure}");
    }
}
