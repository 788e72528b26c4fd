//! Count lattices for the exact planner: every vector of non-negative increments over `g` arms
//! summing to at most `horizon`, layered by sum, with successor links. They depend on neither
//! rewards nor tasks, so they are built once per shape and shared.
//!
//! Within a layer the points come in the lexicographic order of their increments written as a
//! non-decreasing sequence of arms (δ = (2, 0, 1) is 0, 0, 2), the order [`Lattice::build`]
//! generates them in, so a point's index is computed from its increments ([`Lattice::point`])
//! rather than looked up: a hash index of the 320,000 points of eight groups over a 600 s
//! session took 17 MB of every server's memory.
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::{Arc, Mutex, OnceLock};

/// A fast multiplicative hasher for the packed integer keys used here (not DoS resistant; the
/// keys are counts the engine generates itself).
#[derive(Default, Clone, Copy)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0.rotate_left(5) ^ *b as u64).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_u128(&mut self, v: u128) {
        self.write_u64(v as u64);
        self.write_u64((v >> 64) as u64);
    }
}

/// HashMap with [`KeyHasher`].
pub(crate) type KeyMap<K, V> = HashMap<K, V, BuildHasherDefault<KeyHasher>>;

/// Packs up to eight 16-bit counts into one key.
pub(crate) fn pack(counts: &[u16]) -> u128 {
    counts
        .iter()
        .enumerate()
        .fold(0u128, |k, (i, &c)| k | (c as u128) << (16 * i))
}

/// Number of lattice points C(horizon + g, g), saturating.
pub(crate) fn lattice_size(g: usize, horizon: usize) -> f64 {
    let mut r = 1.0f64;
    for i in 1..=g {
        r = r * (horizon + i) as f64 / i as f64;
    }
    r
}

/// The increment lattice of one shape.
pub(crate) struct Lattice {
    /// Number of arms.
    pub g: usize,
    /// Largest increment sum.
    pub horizon: usize,
    /// Increments of each point (first `g` entries used, the rest 0).
    pub delta: Vec<[u16; 8]>,
    /// Points of layer t are `layer_start[t]..layer_start[t+1]`.
    pub layer_start: Vec<usize>,
    /// Successors relative to the next layer: for point p of layer t < horizon, the point one
    /// step along arm a is `layer_start[t + 1] + succ_local[p * g + a]`.
    pub succ_local: Vec<u32>,
    /// Value tables are laid out by layer, then by m, then by point: point p of layer t has its
    /// values for m = 1 ..= horizon − t at `layer_off[t] + (m − 1)·n_t + (p − layer_start[t])`
    /// (m = 0 is always worth 0 and not stored).
    pub layer_off: Vec<usize>,
    /// Total length of a value table.
    pub table_len: usize,
    /// `ways[k * (horizon + 1) + r]`: the non-decreasing sequences of length r over k arms,
    /// C(k + r − 1, r) (what [`Lattice::point`] counts with).
    ways: Vec<usize>,
}

impl Lattice {
    fn build(g: usize, horizon: usize) -> Lattice {
        let mut delta: Vec<[u16; 8]> = vec![[0; 8]];
        let mut layer_start = vec![0, 1];
        for _t in 0..horizon {
            let (lo, hi) = (
                layer_start[layer_start.len() - 2],
                layer_start[layer_start.len() - 1],
            );
            for p in lo..hi {
                let d = delta[p];
                // Generate each composition once: only raise arms at or after the last raised one.
                let last = (0..g).rev().find(|&a| d[a] > 0).unwrap_or(0);
                for a in last..g {
                    let mut n = d;
                    n[a] += 1;
                    delta.push(n);
                }
            }
            layer_start.push(delta.len());
        }
        let top = horizon + 1;
        let mut ways = vec![0usize; (g + 1) * top];
        for k in 0..=g {
            for r in 0..top {
                ways[k * top + r] = match (k, r) {
                    (_, 0) => 1,
                    (0, _) => 0,
                    // A sequence over k arms starts with arm 0 (then any over k) or not (over k − 1).
                    _ => ways[k * top + r - 1] + ways[(k - 1) * top + r],
                };
            }
        }
        let mut lat = Lattice {
            g,
            horizon,
            delta,
            layer_start,
            succ_local: Vec::new(),
            layer_off: Vec::new(),
            table_len: 0,
            ways,
        };
        let (delta, layer_start) = (&lat.delta, &lat.layer_start);
        let mut succ_local = vec![0u32; layer_start[horizon] * g];
        let mut layer_off = Vec::with_capacity(horizon + 2);
        let mut off = 0;
        for t in 0..=horizon {
            let (lo, hi) = (layer_start[t], layer_start[t + 1]);
            layer_off.push(off);
            off += (hi - lo) * (horizon - t);
            if t < horizon {
                let next = layer_start[t + 1];
                for p in lo..hi {
                    for a in 0..g {
                        let mut d = delta[p];
                        d[a] += 1;
                        let q = lat.point(&d[..g]).expect("a successor within the horizon");
                        succ_local[p * g + a] = (q - next) as u32;
                    }
                }
            }
        }
        layer_off.push(off);
        lat.succ_local = succ_local;
        lat.layer_off = layer_off;
        lat.table_len = off;
        lat
    }

    /// Layer (increment sum) of a point.
    pub fn layer_of(&self, p: usize) -> usize {
        self.layer_start.partition_point(|&s| s <= p) - 1
    }

    /// Index in a value table of point `p`'s value for `m` ≥ 1 more steps (m ≤ horizon − layer).
    pub fn value_index(&self, p: usize, m: usize) -> usize {
        let t = self.layer_of(p);
        let lo = self.layer_start[t];
        let n_t = self.layer_start[t + 1] - lo;
        debug_assert!(m >= 1 && m <= self.horizon - t);
        self.layer_off[t] + (m - 1) * n_t + (p - lo)
    }

    /// The point one step along arm `a` from point `p` (not on the top layer).
    #[cfg(test)]
    pub fn successor(&self, p: usize, a: usize) -> usize {
        let t = self.layer_of(p);
        self.layer_start[t + 1] + self.succ_local[p * self.g + a] as usize
    }

    /// The point with these increments (one per arm), if within the lattice: its layer's start
    /// plus the number of the layer's sequences that come before its own (see the module
    /// documentation). Only the first element of each arm's run adds any: those that share
    /// the elements before it and continue with a smaller arm b (no smaller than the previous
    /// element), each followed by any non-decreasing rest over arms b and up.
    pub fn point(&self, delta: &[u16]) -> Option<usize> {
        debug_assert_eq!(delta.len(), self.g);
        let t: usize = delta.iter().map(|&d| d as usize).sum();
        if t > self.horizon {
            return None;
        }
        let top = self.horizon + 1;
        let (mut rank, mut placed, mut prev) = (0, 0, 0);
        for (b, &d) in delta.iter().enumerate() {
            if d == 0 {
                continue;
            }
            let rest = t - placed - 1;
            rank += (prev..b)
                .map(|smaller| self.ways[(self.g - smaller) * top + rest])
                .sum::<usize>();
            placed += d as usize;
            prev = b;
        }
        Some(self.layer_start[t] + rank)
    }

    /// Number of points.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.delta.len()
    }
}

type LatticeCache = Mutex<HashMap<(usize, usize), Arc<Lattice>>>;

/// The shared lattice of a shape, built on first use.
pub(crate) fn lattice(g: usize, horizon: usize) -> Arc<Lattice> {
    static CACHE: OnceLock<LatticeCache> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(l) = cache
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .get(&(g, horizon))
    {
        return l.clone();
    }
    let built = Arc::new(Lattice::build(g, horizon));
    let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
    map.entry((g, horizon)).or_insert(built).clone()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_is_found_from_its_increments_and_nothing_beyond_the_horizon() {
        for (g, horizon) in [(1, 5), (2, 14), (3, 4), (8, 7), (5, 9)] {
            let l = Lattice::build(g, horizon);
            assert_eq!(l.len() as f64, lattice_size(g, horizon));
            for (p, d) in l.delta.iter().enumerate() {
                assert_eq!(
                    l.point(&d[..g]),
                    Some(p),
                    "{g} arms, horizon {horizon}: {d:?}"
                );
            }
            let mut over = [0u16; 8];
            over[g - 1] = horizon as u16 + 1;
            assert_eq!(l.point(&over[..g]), None);
            over[0] += 1;
            over[g - 1] -= 1;
            assert_eq!(l.point(&over[..g]), None, "{over:?}");
        }
    }

    #[test]
    fn lattice_enumerates_every_composition_once() {
        let l = lattice(3, 4);
        assert_eq!(l.len() as f64, lattice_size(3, 4));
        assert_eq!(l.len(), 35);
        for p in 0..l.len() {
            let t = l.layer_of(p);
            assert_eq!(t, l.delta[p].iter().map(|&d| d as usize).sum::<usize>());
            assert!(p >= l.layer_start[t] && p < l.layer_start[t + 1]);
            if t < 4 {
                for a in 0..3 {
                    let s = l.successor(p, a);
                    assert_eq!(l.layer_of(s), t + 1);
                    assert_eq!(l.delta[s][a], l.delta[p][a] + 1);
                }
            }
        }
    }
}
