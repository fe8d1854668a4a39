//! The lesson's computational lab as library functions (used by the
//! examples and checked by tests): the static-map linearity check, the
//! superposition statistic on a dynamic model, and the equilibria of the
//! cubic-stiffness oscillator with their stability.

/// A small deterministic generator of standard normal samples (SplitMix64
/// and Box–Muller), so the checks are reproducible without a dependency.
#[derive(Debug, Clone)]
pub struct Normal {
    state: u64,
    spare: Option<f64>,
}

impl Normal {
    pub fn new(seed: u64) -> Self {
        Normal { state: seed, spare: None }
    }

    fn uniform(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // 53 random bits in (0, 1]
        ((z >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    pub fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Additivity and homogeneity errors of a memoryless map on samples:
/// `max |f(x1 + x2) − f(x1) − f(x2)|` and `max |f(a x1) − a f(x1)|`.
pub fn linearity_errors(f: impl Fn(f64) -> f64, x1: &[f64], x2: &[f64], a: f64) -> (f64, f64) {
    let add = x1.iter().zip(x2).map(|(&p, &q)| (f(p + q) - (f(p) + f(q))).abs()).fold(0.0, f64::max);
    let hom = x1.iter().map(|&p| (f(a * p) - a * f(p)).abs()).fold(0.0, f64::max);
    (add, hom)
}

/// The superposition statistic `ε = ‖y12 − (y1 + y2)‖ / (‖y12‖ + ‖y1 + y2‖)`
/// (2-norms over the samples): 0 for a linear system, O(1) when
/// superposition fails.
pub fn superposition_statistic(y1: &[f64], y2: &[f64], y12: &[f64]) -> f64 {
    let n = y1.len().min(y2.len()).min(y12.len());
    let (mut num, mut a, mut b) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let s = y1[i] + y2[i];
        num += (y12[i] - s).powi(2);
        a += y12[i].powi(2);
        b += s.powi(2);
    }
    let den = a.sqrt() + b.sqrt();
    if den == 0.0 { 0.0 } else { num.sqrt() / den }
}

/// One equilibrium of `m x'' + c x' + k x + k3 x³ = F0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Equilibrium {
    pub x: f64,
    /// Eigenvalues of the Jacobian `[[0, 1], [−(k + 3 k3 x²)/m, −c/m]]`
    /// as `(re, im)` pairs.
    pub eigenvalues: [(f64, f64); 2],
    /// All eigenvalues in the open left half-plane.
    pub stable: bool,
}

/// The equilibria `k3 x³ + k x − F0 = 0` (one or three real roots, by the
/// `roots` crate's cubic solver) and their stability.
pub fn cubic_equilibria(m: f64, c: f64, k: f64, k3: f64, f0: f64) -> Vec<Equilibrium> {
    let xs: Vec<f64> = if k3 != 0.0 {
        match roots::find_roots_cubic(k3, 0.0, k, -f0) {
            roots::Roots::No(r) => r.to_vec(),
            roots::Roots::One(r) => r.to_vec(),
            roots::Roots::Two(r) => r.to_vec(),
            roots::Roots::Three(r) => r.to_vec(),
            roots::Roots::Four(r) => r.to_vec(),
        }
    } else if k != 0.0 {
        vec![f0 / k]
    } else {
        Vec::new()
    };
    xs.into_iter()
        .map(|x| {
            // λ² + (c/m) λ + s/m = 0 with s = k + 3 k3 x²
            let s = k + 3.0 * k3 * x * x;
            let (p, q) = (c / m, s / m);
            let disc = p * p / 4.0 - q;
            let eigenvalues = if disc >= 0.0 {
                let r = disc.sqrt();
                [(-p / 2.0 + r, 0.0), (-p / 2.0 - r, 0.0)]
            } else {
                let w = (-disc).sqrt();
                [(-p / 2.0, w), (-p / 2.0, -w)]
            };
            let stable = eigenvalues.iter().all(|e| e.0 < 0.0);
            Equilibrium { x, eigenvalues, stable }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_linear_maps_pass_the_linearity_check() {
        let mut g = Normal::new(7);
        let x1: Vec<f64> = (0..1000).map(|_| g.sample()).collect();
        let x2: Vec<f64> = (0..1000).map(|_| g.sample()).collect();
        let check = |f: &dyn Fn(f64) -> f64| linearity_errors(f, &x1, &x2, 1.7);
        let (a, h) = check(&|x| 2.0 * x);
        assert!(a < 1e-14 && h < 1e-14);
        let (a, h) = check(&|x| x + 1.0);
        assert!((a - 1.0).abs() < 1e-12 && (h - 0.7).abs() < 1e-12, "affine: T[0] ≠ 0");
        let (a, _) = check(&|x| x * x);
        assert!(a > 1.0);
        let (a, h) = check(&|x| x.clamp(-1.0, 1.0));
        assert!(a > 0.1 && h > 0.1);
        // the samples look standard normal
        let mean = x1.iter().sum::<f64>() / 1000.0;
        let var = x1.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 999.0;
        assert!(mean.abs() < 0.1 && (var - 1.0).abs() < 0.15);
    }

    #[test]
    fn cubic_equilibria_one_or_three() {
        // hardening spring: one equilibrium, stable
        let e = cubic_equilibria(1.0, 0.4, 4.0, 8.0, 1.0);
        assert_eq!(e.len(), 1);
        assert!(e[0].stable && (8.0 * e[0].x.powi(3) + 4.0 * e[0].x - 1.0).abs() < 1e-12);
        // softening-negative stiffness (double well): three, the middle unstable
        let mut e = cubic_equilibria(1.0, 0.4, -4.0, 8.0, 0.1);
        e.sort_by(|a, b| a.x.total_cmp(&b.x));
        assert_eq!(e.len(), 3);
        assert_eq!(e.iter().map(|q| q.stable).collect::<Vec<_>>(), [true, false, true]);
    }

    #[test]
    fn superposition_statistic_is_zero_for_sums() {
        let y1 = [1.0, 2.0, 3.0];
        let y2 = [0.5, -1.0, 2.0];
        let y12 = [1.5, 1.0, 5.0];
        assert_eq!(superposition_statistic(&y1, &y2, &y12), 0.0);
        assert!(superposition_statistic(&y1, &y2, &[3.0, 3.0, 3.0]) > 0.1);
    }
}
