//! Habitat's episode sampling, reproduced exactly: which `num_episode_sample` episodes a
//! Habitat evaluation runs, and in which order, for a given seed.
//!
//! `habitat.core.dataset.EpisodeIterator` does, with `seed = config.habitat.seed` (100 by
//! default):
//! 1. `random.seed(seed)` and `np.random.seed(seed)`;
//! 2. `episodes = np.random.choice(episodes, num_episode_sample, replace=False)` when
//!    `num_episode_sample >= 0`, which is NumPy's legacy `permutation(len)[:k]`;
//! 3. `random.shuffle(episodes)` when `shuffle` (true by default);
//! 4. episodes grouped by scene, in order of first appearance, when `group_by_scene`
//!    (true by default).
//!
//! Both generators are MT19937: NumPy's legacy seeding of an integer is `init_genrand(seed)`,
//! Python's `random.seed(int)` is `init_by_array` of the integer's 32-bit words. The unit
//! tests compare against sequences produced by CPython and NumPy.

const N: usize = 624;
const M: usize = 397;

/// The Mersenne Twister MT19937 (32-bit).
#[derive(Clone)]
pub struct Mt19937 {
    mt: [u32; N],
    index: usize,
}

impl Mt19937 {
    /// `init_genrand(seed)`: NumPy's legacy `RandomState(seed)` for an integer seed.
    pub fn init_genrand(seed: u32) -> Self {
        let mut mt = [0u32; N];
        mt[0] = seed;
        for i in 1..N {
            mt[i] = 1_812_433_253u32
                .wrapping_mul(mt[i - 1] ^ (mt[i - 1] >> 30))
                .wrapping_add(i as u32);
        }
        Self { mt, index: N }
    }

    /// `init_by_array(key)`: Python's `random.seed(n)` with `key` the 32-bit words of |n|,
    /// least significant first.
    pub fn init_by_array(key: &[u32]) -> Self {
        let mut s = Self::init_genrand(19_650_218);
        let mt = &mut s.mt;
        let (mut i, mut j) = (1usize, 0usize);
        let len = key.len().max(1);
        for _ in 0..N.max(len) {
            let prev = mt[i - 1] ^ (mt[i - 1] >> 30);
            mt[i] = (mt[i] ^ prev.wrapping_mul(1_664_525))
                .wrapping_add(key.get(j).copied().unwrap_or(0))
                .wrapping_add(j as u32);
            i += 1;
            j += 1;
            if i >= N {
                mt[0] = mt[N - 1];
                i = 1;
            }
            if j >= len {
                j = 0;
            }
        }
        for _ in 0..N - 1 {
            let prev = mt[i - 1] ^ (mt[i - 1] >> 30);
            mt[i] = (mt[i] ^ prev.wrapping_mul(1_566_083_941)).wrapping_sub(i as u32);
            i += 1;
            if i >= N {
                mt[0] = mt[N - 1];
                i = 1;
            }
        }
        mt[0] = 0x8000_0000;
        s
    }

    /// Python's `random.seed(n)` for a non-negative integer.
    pub fn python_seed(n: u64) -> Self {
        let lo = n as u32;
        let hi = (n >> 32) as u32;
        if hi == 0 {
            Self::init_by_array(&[lo])
        } else {
            Self::init_by_array(&[lo, hi])
        }
    }

    fn twist(&mut self) {
        for i in 0..N {
            let y = (self.mt[i] & 0x8000_0000) | (self.mt[(i + 1) % N] & 0x7fff_ffff);
            let mut v = self.mt[(i + M) % N] ^ (y >> 1);
            if y & 1 != 0 {
                v ^= 0x9908_b0df;
            }
            self.mt[i] = v;
        }
        self.index = 0;
    }

    /// The next 32-bit output.
    pub fn next_u32(&mut self) -> u32 {
        if self.index >= N {
            self.twist();
        }
        let mut y = self.mt[self.index];
        self.index += 1;
        y ^= y >> 11;
        y ^= (y << 7) & 0x9d2c_5680;
        y ^= (y << 15) & 0xefc6_0000;
        y ^ (y >> 18)
    }

    /// NumPy's `random_interval(max)`: uniform in `0..=max` by masked rejection.
    pub fn numpy_interval(&mut self, max: u32) -> u32 {
        if max == 0 {
            return 0;
        }
        let mut mask = max;
        mask |= mask >> 1;
        mask |= mask >> 2;
        mask |= mask >> 4;
        mask |= mask >> 8;
        mask |= mask >> 16;
        loop {
            let v = self.next_u32() & mask;
            if v <= max {
                return v;
            }
        }
    }

    /// Python's `_randbelow(n)` (getrandbits rejection), for `n` < 2^32.
    pub fn python_randbelow(&mut self, n: u32) -> u32 {
        let k = 32 - n.leading_zeros();
        loop {
            let r = self.next_u32() >> (32 - k);
            if r < n {
                return r;
            }
        }
    }
}

/// NumPy's legacy `RandomState(seed).permutation(n)`.
pub fn numpy_permutation(seed: u32, n: usize) -> Vec<usize> {
    let mut rng = Mt19937::init_genrand(seed);
    let mut v: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.numpy_interval(i as u32) as usize;
        v.swap(i, j);
    }
    v
}

/// Python's `random.shuffle(v)` on a generator seeded as `random.seed(seed)`.
pub fn python_shuffle<T>(rng: &mut Mt19937, v: &mut [T]) {
    for i in (1..v.len()).rev() {
        let j = rng.python_randbelow(i as u32 + 1) as usize;
        v.swap(i, j);
    }
}

/// Habitat's episode iterator options that decide the episodes and their order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HabitatSampling {
    /// `num_episode_sample`: how many episodes; `None` (Habitat's -1) keeps all.
    pub num_episode_sample: Option<usize>,
    /// `habitat.seed` (100 by default).
    pub seed: u64,
    /// `iterator_options.shuffle` (true by default).
    pub shuffle: bool,
    /// `iterator_options.group_by_scene` (true by default).
    pub group_by_scene: bool,
}

impl Default for HabitatSampling {
    fn default() -> Self {
        Self {
            num_episode_sample: None,
            seed: 100,
            shuffle: true,
            group_by_scene: true,
        }
    }
}

/// The indices (into `scene_ids`, one per episode in file order) of the episodes Habitat's
/// iterator yields, in its order. A seed of 0 leaves both generators unseeded in Habitat
/// (`if seed:`), which is not reproducible; here it seeds them with 0.
pub fn habitat_order(scene_ids: &[&str], s: &HabitatSampling) -> Vec<usize> {
    let n = scene_ids.len();
    let mut idx: Vec<usize> = match s.num_episode_sample {
        Some(k) => {
            let mut p = numpy_permutation(s.seed as u32, n);
            p.truncate(k.min(n));
            p
        }
        None => (0..n).collect(),
    };
    if s.shuffle {
        let mut rng = Mt19937::python_seed(s.seed);
        python_shuffle(&mut rng, &mut idx);
    }
    if s.group_by_scene {
        let mut first: Vec<&str> = Vec::new();
        for &i in &idx {
            if !first.contains(&scene_ids[i]) {
                first.push(scene_ids[i]);
            }
        }
        // a stable sort by the scene's first appearance
        idx.sort_by_key(|&i| first.iter().position(|s| *s == scene_ids[i]));
    }
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_mt19937_outputs() {
        // init_genrand(5489), the reference implementation's default seed: first outputs
        let mut r = Mt19937::init_genrand(5489);
        assert_eq!(r.next_u32(), 3_499_211_612);
        assert_eq!(r.next_u32(), 581_869_302);
        // init_by_array({0x123, 0x234, 0x345, 0x456}) from mt19937ar.out
        let mut r = Mt19937::init_by_array(&[0x123, 0x234, 0x345, 0x456]);
        assert_eq!(r.next_u32(), 1_067_595_299);
        assert_eq!(r.next_u32(), 955_945_823);
    }

    // The expected sequences below were printed by CPython 3.11 and NumPy 2:
    //   np.random.seed(100); np.random.permutation(20)
    //   np.random.seed(100); np.random.choice(list(range(30)), 7, replace=False)
    //   random.seed(100); l = list(range(20)); random.shuffle(l)
    //   random.seed(2**40 + 7); l = list(range(10)); random.shuffle(l)
    #[test]
    fn numpy_legacy_permutation_and_choice() {
        assert_eq!(
            numpy_permutation(100, 20),
            [17, 19, 11, 18, 13, 6, 16, 1, 9, 14, 12, 5, 2, 4, 10, 0, 15, 7, 3, 8]
        );
        assert_eq!(numpy_permutation(100, 30)[..7], [9, 26, 28, 13, 5, 12, 27]);
    }

    #[test]
    fn python_random_shuffle() {
        let mut v: Vec<u32> = (0..20).collect();
        python_shuffle(&mut Mt19937::python_seed(100), &mut v);
        assert_eq!(
            v,
            [7, 15, 19, 0, 2, 3, 13, 9, 10, 17, 1, 8, 6, 16, 11, 12, 5, 18, 14, 4]
        );
        let mut v: Vec<u32> = (0..10).collect();
        python_shuffle(&mut Mt19937::python_seed((1 << 40) + 7), &mut v);
        assert_eq!(v, [0, 5, 2, 3, 6, 1, 8, 4, 7, 9]);
    }

    /// Habitat's whole iterator (choice, shuffle, group by scene) on 12 episodes over 4 scenes,
    /// `num_episode_sample = 7`, seed 100, as the Python lines in the module doc compute it.
    #[test]
    fn habitat_iterator_order() {
        let scenes = ["a", "a", "b", "c", "b", "a", "c", "c", "d", "b", "a", "d"];
        let s = HabitatSampling {
            num_episode_sample: Some(7),
            ..Default::default()
        };
        assert_eq!(habitat_order(&scenes, &s), [9, 4, 2, 1, 0, 5, 6]);
        let all = habitat_order(
            &scenes,
            &HabitatSampling {
                shuffle: false,
                group_by_scene: false,
                ..Default::default()
            },
        );
        assert_eq!(all, (0..12).collect::<Vec<_>>());
    }
}
