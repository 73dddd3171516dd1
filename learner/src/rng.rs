//! The crate's own random numbers: ChaCha8 streams whose full state (seed, stream, word
//! position) goes into checkpoints, so a resumed run draws exactly the numbers the uninterrupted
//! run would have drawn.
//!
//! libtorch's global generator is deliberately not used: it is process-wide (tests running in
//! parallel threads would perturb each other) and its state is not part of our checkpoint.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Independent streams derived from the run seed, one per purpose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    Init = 1,
    ActionNoise = 2,
    Minibatch = 3,
}

/// A ChaCha8 generator for one purpose.
pub fn stream(seed: u64, which: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(which as u64);
    rng
}

/// Serializable ChaCha8 position. `word_pos` is a u128, stored as a decimal string because JSON
/// numbers are f64-limited in many readers.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Eq)]
pub struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    pub word_pos: String,
}

impl RngState {
    pub fn capture(rng: &ChaCha8Rng) -> Self {
        RngState {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub fn restore(&self) -> Option<ChaCha8Rng> {
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().ok()?);
        Some(rng)
    }
}

/// Fills `out` with standard normal samples (Box–Muller in f64, rounded to f32).
pub fn fill_standard_normal(rng: &mut ChaCha8Rng, out: &mut [f32]) {
    let mut chunks = out.chunks_exact_mut(2);
    for pair in &mut chunks {
        let (a, b) = box_muller(rng);
        pair[0] = a as f32;
        pair[1] = b as f32;
    }
    if let [last] = chunks.into_remainder() {
        *last = box_muller(rng).0 as f32;
    }
}

fn box_muller(rng: &mut ChaCha8Rng) -> (f64, f64) {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// A uniformly random permutation of `0..n` (Fisher–Yates).
pub fn permutation(rng: &mut ChaCha8Rng, n: usize) -> Vec<i64> {
    let mut p: Vec<i64> = (0..n as i64).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        p.swap(i, j);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_roundtrip_continues_the_sequence() {
        let mut a = stream(5, Stream::ActionNoise);
        let mut buf = [0f32; 7];
        fill_standard_normal(&mut a, &mut buf);
        let saved = RngState::capture(&a);
        let json = serde_json::to_string(&saved).unwrap();
        let mut b = serde_json::from_str::<RngState>(&json)
            .unwrap()
            .restore()
            .unwrap();
        let (mut x, mut y) = ([0f32; 9], [0f32; 9]);
        fill_standard_normal(&mut a, &mut x);
        fill_standard_normal(&mut b, &mut y);
        assert_eq!(x, y);
    }

    #[test]
    fn normal_moments_and_permutation() {
        let mut r = stream(1, Stream::Init);
        let mut v = vec![0f32; 100_000];
        fill_standard_normal(&mut r, &mut v);
        let mean = v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(
            mean.abs() < 0.02 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
        let mut p = permutation(&mut r, 1000);
        p.sort();
        assert_eq!(p, (0..1000).collect::<Vec<i64>>());
    }
}
