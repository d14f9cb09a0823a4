//! Counter-based randomness: every random quantity is a hash of the scene seed
//! and a fixed tag path (what it is for, which epoch, which frame, which pixel).
//! Nothing depends on the order in which values are drawn, so rows rendered on
//! different threads, or frames rendered in another order, give the same bytes.

/// The SplitMix64 finaliser: a cheap, well-mixed 64-bit bijection.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A hash of a path of integers (seed, tag, indices…).
pub fn hash(parts: &[u64]) -> u64 {
    parts.iter().fold(0x243f_6a88_85a3_08d3, |h, &p| {
        mix64(h.wrapping_add(0x9e37_79b9_7f4a_7c15) ^ p)
    })
}

/// A uniform value in [0, 1) from 53 bits of `h`.
pub fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal value from hash `h` (Box–Muller on two derived uniforms).
pub fn gaussian(h: u64) -> f64 {
    let u1 = unit(mix64(h ^ 0x51)).max(1e-300);
    let u2 = unit(mix64(h ^ 0xa7));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// An approximately standard normal value from hash `h`: the Irwin–Hall sum of
/// four 16-bit uniforms, rescaled. Sensor noise needs millions of these and no
/// tails beyond ±3.5σ, so it skips the logarithm and cosine of Box–Muller.
pub fn quick_gaussian(h: u64) -> f64 {
    let sum: u64 = (0..4).map(|k| (h >> (16 * k)) & 0xffff).sum();
    (sum as f64 / 65535.0 - 2.0) * 3.0f64.sqrt()
}

/// Tags that keep the random streams of different purposes apart.
pub mod tag {
    pub const CRACK: u64 = 1;
    pub const SPALL: u64 = 2;
    pub const JITTER: u64 = 3;
    pub const PRIOR: u64 = 4;
    pub const LIGHT: u64 = 5;
    pub const SENSOR: u64 = 6;
    pub const TEXTURE: u64 = 7;
}

/// A sequential stream for planning (defect shapes, poses), seeded by a tag
/// path; the number of draws is fixed by the code, not by data.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    pub fn new(parts: &[u64]) -> Self {
        Self { state: hash(parts) }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.state)
    }

    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        unit(self.next_u64())
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        gaussian(self.next_u64())
    }

    /// A direction uniform on the unit sphere.
    pub fn unit_vector(&mut self) -> super::math::V3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        super::math::v3(r * phi.cos(), r * phi.sin(), z)
    }
}

/// Smooth value noise in [−1, 1] on a unit lattice: hashed corner values,
/// smoothstep-blended. `key` separates independent noise fields.
pub fn value_noise(key: u64, u: f64, v: f64) -> f64 {
    let (fu, fv) = (u.floor(), v.floor());
    let (iu, iv) = (fu as i64, fv as i64);
    let (tu, tv) = (u - fu, v - fv);
    let su = tu * tu * (3.0 - 2.0 * tu);
    let sv = tv * tv * (3.0 - 2.0 * tv);
    let corner = |du: i64, dv: i64| {
        let h = hash(&[key, (iu + du) as u64, (iv + dv) as u64]);
        unit(h) * 2.0 - 1.0
    };
    let a = corner(0, 0) + (corner(1, 0) - corner(0, 0)) * su;
    let b = corner(0, 1) + (corner(1, 1) - corner(0, 1)) * su;
    a + (b - a) * sv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let mut a = Rng::new(&[7, tag::CRACK]);
        let mut b = Rng::new(&[7, tag::CRACK]);
        let mut c = Rng::new(&[7, tag::SPALL]);
        let xa: Vec<u64> = (0..4).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..4).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..4).map(|_| c.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn noise_is_bounded_and_continuous() {
        for i in 0..200 {
            let u = i as f64 * 0.137;
            let n = value_noise(3, u, 0.5 * u);
            assert!((-1.0..=1.0).contains(&n));
            let m = value_noise(3, u + 1e-6, 0.5 * u);
            assert!((n - m).abs() < 1e-4);
        }
    }
}
