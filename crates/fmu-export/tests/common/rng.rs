//! The seeded generator of the random call sequences (a plain xorshift: a failure names its
//! sequence, which replays), with the wild values they feed the C ABI.

pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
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
