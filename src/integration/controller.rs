//! Step-size control: Hairer's PI controller (Lund stabilization) and
//! starting-step heuristic, as in `dopri5.f` / `dop853.f`.

/// PI step-size controller.
///
/// `h_new = h · clamp( err^(−(1/q − 0.75β)) · err_prev^β / safety )`, with
/// the growth factor bounded by `fac_max` and the shrink factor by
/// `fac_min`; no growth right after a rejected step (Hairer, *Solving ODEs
/// I*, §II.4 and the PI variant of Gustafsson).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Controller {
    safety: f64,
    fac_min: f64,
    fac_max: f64,
    beta: f64,
    expo: f64,
    /// `err_prev^β`, the previous accepted step's error (at least 1e-4)
    /// raised to β once when it is set, so that a step costs one `powf`
    /// (the current error's) instead of two; `1` for β = 0 (DOP853), where
    /// `x.powf(0.0)` is exactly 1 for every finite `x`.
    err_prev_pow: f64,
    rejected_last: bool,
}

impl Controller {
    pub(crate) fn new(order: f64, fac_min: f64, fac_max: f64, beta: f64) -> Self {
        Controller {
            safety: 0.9,
            fac_min,
            fac_max,
            beta,
            expo: 1.0 / order - 0.75 * beta,
            err_prev_pow: Self::power(1e-4, beta),
            rejected_last: false,
        }
    }

    /// `err^β`: exactly what `err.powf(beta)` gives (`powf(x, 0) = 1` for
    /// every `x`, so the β = 0 shortcut changes no float).
    fn power(err: f64, beta: f64) -> f64 {
        if beta == 0.0 { 1.0 } else { err.powf(beta) }
    }

    /// Next step after accepting a step of size `h` with error `err ≤ 1`.
    pub(crate) fn accept(&mut self, h: f64, err: f64) -> f64 {
        let fac11 = err.max(1e-300).powf(self.expo);
        // Quotient h/h_new, bounded in [1/fac_max, 1/fac_min].
        let q = (fac11 / self.err_prev_pow / self.safety).clamp(1.0 / self.fac_max, 1.0 / self.fac_min);
        let mut h_new = h / q;
        self.err_prev_pow = Self::power(err.max(1e-4), self.beta);
        if self.rejected_last {
            h_new = h_new.min(h);
        }
        self.rejected_last = false;
        h_new
    }

    /// Smaller step after rejecting a step of size `h` with error `err > 1`.
    pub(crate) fn reject(&mut self, h: f64, err: f64) -> f64 {
        let fac11 = err.powf(self.expo);
        self.rejected_last = true;
        h / (fac11 / self.safety).min(1.0 / self.fac_min)
    }

    /// Shrink after a step whose stages were not finite.
    pub(crate) fn reject_non_finite(&mut self, h: f64) -> f64 {
        self.rejected_last = true;
        h * self.fac_min
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The controller before the cached power: `err_prev.powf(β)` on every
    /// accepted step. The cached one must give the same floats.
    struct Uncached {
        c: Controller,
        err_prev: f64,
    }

    impl Uncached {
        fn accept(&mut self, h: f64, err: f64) -> f64 {
            let c = &mut self.c;
            let fac11 = err.max(1e-300).powf(c.expo);
            let q = (fac11 / self.err_prev.powf(c.beta) / c.safety).clamp(1.0 / c.fac_max, 1.0 / c.fac_min);
            let mut h_new = h / q;
            self.err_prev = err.max(1e-4);
            if c.rejected_last {
                h_new = h_new.min(h);
            }
            c.rejected_last = false;
            h_new
        }
    }

    #[test]
    fn cached_power_gives_bit_identical_steps() {
        // DP5's (β = 0.04) and DOP853's (β = 0) parameters; errors over
        // many decades, rejections in between
        for (order, fac_min, fac_max, beta) in [(5.0, 0.2, 10.0, 0.04), (8.0, 0.333, 6.0, 0.0)] {
            let mut new = Controller::new(order, fac_min, fac_max, beta);
            let mut old = Uncached { c: Controller::new(order, fac_min, fac_max, beta), err_prev: 1e-4 };
            let (mut h_new, mut h_old) = (0.01, 0.01);
            let mut err: f64 = 0.37;
            for k in 0..2000 {
                // a deterministic error sequence in (1e-9, 3)
                err = (err * 7.31 + 0.113).fract().max(1e-9) * if k % 5 == 0 { 3.0 } else { 0.9 };
                if err > 1.0 {
                    h_new = new.reject(h_new, err);
                    h_old = old.c.reject(h_old, err);
                } else {
                    h_new = new.accept(h_new, err);
                    h_old = old.accept(h_old, err);
                }
                assert_eq!(h_new.to_bits(), h_old.to_bits(), "step {k}, beta {beta}");
            }
        }
    }

    #[test]
    fn controller_grows_on_small_error_and_shrinks_on_large() {
        let mut c = Controller::new(5.0, 0.2, 10.0, 0.04);
        let h = 0.1;
        let grown = c.accept(h, 1e-3);
        assert!(grown > h && grown <= 10.0 * h);
        let shrunk = c.reject(h, 100.0);
        assert!(shrunk < h && shrunk >= 0.2 * h);
        // right after a rejection no growth
        assert!(c.accept(h, 1e-8) <= h);
    }
}
