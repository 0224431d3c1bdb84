//! A small seeded mutator, so that the workspace's tests fuzz every target a little without
//! libFuzzer: bit flips, interesting bytes and numbers, deletions, duplications, truncations
//! and splices of corpus files. It has no coverage guidance; `scripts/fuzz.sh` runs the real
//! fuzzer.

/// A xorshift64* generator (Vigna 2016): seeded, reproducible.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (0 is replaced by a fixed odd constant).
    pub fn new(seed: u64) -> Self {
        Self(if seed == 0 {
            0x9E37_79B9_7F4A_7C15
        } else {
            seed
        })
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// A number below `n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }
}

const BYTES: [u8; 12] = [
    0, 1, 0x7f, 0x80, 0xff, b'\n', b',', b'"', b'=', b'[', b'-', b'#',
];
const WORDS: [&[u8]; 12] = [
    b"nan",
    b"inf",
    b"-1",
    b"0",
    b"4294967295",
    b"18446744073709551616",
    b"1e308",
    b"-0",
    b"\xff\xfe",
    b"\r\n",
    b"\"",
    b"65536",
];

/// One input mutated from `base` (and, for splices, `other`), at most `max_len` bytes.
pub fn mutate(rng: &mut Rng, base: &[u8], other: &[u8], max_len: usize) -> Vec<u8> {
    let mut out = base.to_vec();
    let steps = 1 + rng.below(4);
    for _ in 0..steps {
        let n = out.len();
        match rng.below(9) {
            0 if n > 0 => {
                let i = rng.below(n);
                out[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                out[i] = BYTES[rng.below(BYTES.len())];
            }
            2 => {
                let i = rng.below(n + 1);
                let w = WORDS[rng.below(WORDS.len())];
                out.splice(i..i, w.iter().copied());
            }
            3 if n > 0 => {
                let i = rng.below(n);
                let k = 1 + rng.below((n - i).min(64));
                out.drain(i..i + k);
            }
            4 if n > 0 => {
                let i = rng.below(n);
                let k = 1 + rng.below((n - i).min(256));
                let chunk: Vec<u8> = out[i..i + k].to_vec();
                let at = rng.below(n + 1);
                out.splice(at..at, chunk);
            }
            5 if n > 0 => out.truncate(rng.below(n)),
            6 if !other.is_empty() => {
                let cut = rng.below(n + 1);
                let from = rng.below(other.len());
                out.truncate(cut);
                out.extend_from_slice(&other[from..]);
            }
            7 if n > 0 => {
                // A digit run replaced by a large or negative number.
                let i = rng.below(n);
                if out[i].is_ascii_digit() {
                    let w = WORDS[rng.below(WORDS.len())];
                    out.splice(i..=i, w.iter().copied());
                }
            }
            8 if n >= 4 => {
                // A 32-bit field set to an extreme value (binary headers).
                let i = rng.below(n - 3);
                let v: u32 = [0, 1, u32::MAX, 0x7fff_ffff, 0x8000_0000, 65536][rng.below(6)];
                out[i..i + 4].copy_from_slice(&v.to_be_bytes());
            }
            _ => {}
        }
    }
    out.truncate(max_len);
    out
}
