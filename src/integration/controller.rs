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
    err_prev: f64,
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
            err_prev: 1e-4,
            rejected_last: false,
        }
    }

    /// Next step after accepting a step of size `h` with error `err ≤ 1`.
    pub(crate) fn accept(&mut self, h: f64, err: f64) -> f64 {
        let fac11 = err.max(1e-300).powf(self.expo);
        // Quotient h/h_new, bounded in [1/fac_max, 1/fac_min].
        let q = (fac11 / self.err_prev.powf(self.beta) / self.safety).clamp(1.0 / self.fac_max, 1.0 / self.fac_min);
        let mut h_new = h / q;
        self.err_prev = err.max(1e-4);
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
