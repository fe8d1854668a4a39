//! What every Rosenbrock method here shares: the Jacobian (the model's own,
//! or forward differences), `∂f/∂t`, the iteration matrix
//! `G = I/(hγ) − J` and its LU factors, and the counters behind
//! [`Stats::jacobians`](crate::Stats) and `factorizations`.
//!
//! A method ([`Ros4`](super::Ros4), [`Rodas5P`](super::Rodas5P)) owns one
//! [`Linearization`] and its stage vectors; per step it calls
//! [`Linearization::jacobian`], [`Linearization::factor`] with its `hγ`,
//! then [`Linearization::solve`] once per stage.
//!
//! With a declared band ([`Model::jacobian_bandwidth`], `(ml, mu)`) the
//! Jacobian is kept in band storage ([`Band`]): by colored forward
//! differences (Curtis–Powell–Reid: the columns `j ≡ c mod (ml + mu + 1)`
//! share one perturbed evaluation, since no row reads two of them), or the
//! model's own Jacobian copied in when it has nothing outside the band;
//! `G` is factored by a banded LU with partial pivoting in LAPACK's `dgbtrf`
//! layout (`ml` extra superdiagonals for the fill-in of the row swaps) and
//! solved in `O(n·(2ml + mu))`.

use nalgebra::{DefaultAllocator, Dim, OMatrix, allocator::Allocator};

use super::{Field, work};
use crate::model::{Model, State};

/// LU with partial pivoting in place (`piv[k]` is the row swapped into k).
/// Written out rather than nalgebra's `lu()` so that the method needs no
/// bounds beyond `Allocator<N, N>` on the dimension. False if singular.
fn lu_factor<N: Dim>(a: &mut OMatrix<f64, N, N>, piv: &mut [usize]) -> bool
where
    DefaultAllocator: Allocator<N, N>,
{
    let n = a.nrows();
    for k in 0..n {
        let p = (k..n).max_by(|&i, &j| a[(i, k)].abs().total_cmp(&a[(j, k)].abs())).unwrap_or(k);
        piv[k] = p;
        if a[(p, k)] == 0.0 || !a[(p, k)].is_finite() {
            return false;
        }
        if p != k {
            a.swap_rows(p, k);
        }
        let d = a[(k, k)];
        for i in k + 1..n {
            let l = a[(i, k)] / d;
            a[(i, k)] = l;
            if l != 0.0 {
                for j in k + 1..n {
                    let v = a[(k, j)];
                    a[(i, j)] -= l * v;
                }
            }
        }
    }
    true
}

/// Solve with the factors of [`lu_factor`], in place.
fn lu_solve<N: Dim>(a: &OMatrix<f64, N, N>, piv: &[usize], b: &mut State<N>)
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    let n = a.nrows();
    for (k, &p) in piv.iter().enumerate().take(n) {
        b.swap_rows(k, p);
    }
    for i in 0..n {
        let mut v = b[i];
        for j in 0..i {
            v -= a[(i, j)] * b[j];
        }
        b[i] = v;
    }
    for i in (0..n).rev() {
        let mut v = b[i];
        for j in i + 1..n {
            v -= a[(i, j)] * b[j];
        }
        b[i] = v / a[(i, i)];
    }
}

/// A banded `n × n` matrix with `ml` subdiagonals and `mu` superdiagonals
/// in LAPACK's band layout, column-major with `ld` rows per column: entry
/// `(i, j)` at `a[off + i − j + j·ld]`, where `off = ld − ml − 1` is the
/// row of the first stored superdiagonal's top. The Jacobian is stored with
/// `ld = ml + mu + 1` (`off = mu`); the LU factors of `G` with
/// `ld = 2ml + mu + 1` (`off = ml + mu`: `ml` more superdiagonals for the
/// fill-in of the row swaps, as `dgbtrf`).
#[derive(Debug, Clone, Default)]
pub(crate) struct Band {
    pub(crate) n: usize,
    pub(crate) ml: usize,
    pub(crate) mu: usize,
    /// Rows per column.
    pub(crate) ld: usize,
    pub(crate) a: Vec<f64>,
    /// After [`band_lu_factor`]: `U` row by row, `ml + mu + 1` entries per
    /// row from the diagonal on (the back substitution reads rows).
    pub(crate) u_rows: Vec<f64>,
}

impl Band {
    /// Resize to `n` with bandwidths `(ml, mu)` and `extra` more
    /// superdiagonals, all zero (allocates only when it grows).
    pub(crate) fn reset(&mut self, n: usize, ml: usize, mu: usize, extra: usize) {
        self.n = n;
        self.ml = ml;
        self.mu = mu;
        self.ld = ml + mu + extra + 1;
        self.a.clear();
        self.a.resize(self.ld * n, 0.0);
    }

    /// The storage index of `(i, j)`, which must be inside the stored band
    /// (`j ≤ i + ld − ml − 1`, `i ≤ j + ml`).
    #[inline(always)]
    pub(crate) fn at(&self, i: usize, j: usize) -> usize {
        self.ld - self.ml - 1 + i - j + j * self.ld
    }

    /// The rows `lo..hi` of column `j` inside the band `(ml, mu)`.
    #[inline(always)]
    pub(crate) fn rows(&self, j: usize) -> std::ops::Range<usize> {
        j.saturating_sub(self.mu)..(j + self.ml + 1).min(self.n)
    }
}

/// Banded LU with partial pivoting in place (LAPACK's `dgbtf2`): `lu`
/// holds `G` in its `(ml, mu)` band with `ml` zero superdiagonals above it
/// (`Band::reset(n, ml, mu, ml)`); on return `U` (bandwidth `ml + mu`) and
/// the multipliers of each column below the diagonal, `piv[j]` the row
/// swapped into `j`. The swaps are not applied to earlier columns' multipliers
/// ([`band_lu_solve`] interleaves them). False if a pivot is zero or not
/// finite. `O(n·ml·(ml + mu))`.
pub(crate) fn band_lu_factor(lu: &mut Band, piv: &mut [usize]) -> bool {
    let (n, ml, kv) = (lu.n, lu.ml, lu.ml + lu.mu);
    // the last column touched by the row swaps so far
    let mut ju = 0;
    for (j, pj) in piv.iter_mut().enumerate().take(n) {
        let km = ml.min(n - 1 - j);
        let d = lu.at(j, j);
        let mut p = 0;
        // the last of equal candidates, as the dense `lu_factor`
        for r in 1..=km {
            if lu.a[d + r].abs() >= lu.a[d + p].abs() {
                p = r;
            }
        }
        *pj = j + p;
        let pv = lu.a[d + p];
        if pv == 0.0 || !pv.is_finite() {
            return false;
        }
        ju = ju.max((j + kv - ml + p).min(n - 1));
        if p != 0 {
            for c in j..=ju {
                let (a, b) = (lu.at(j, c), lu.at(j + p, c));
                lu.a.swap(a, b);
            }
        }
        let inv = lu.a[d];
        for r in 1..=km {
            lu.a[d + r] /= inv;
        }
        for c in j + 1..=ju {
            // (j, c) lies after the diagonal (j, j) in storage: the
            // multipliers and the column updated are disjoint slices
            let base = lu.at(j, c);
            let (head, tail) = lu.a.split_at_mut(base);
            let top = tail[0];
            if top != 0.0 {
                for (x, &l) in tail[1..=km].iter_mut().zip(&head[d + 1..=d + km]) {
                    *x -= l * top;
                }
            }
        }
    }
    // U by rows, zero past the last column
    let w = kv + 1;
    lu.u_rows.clear();
    lu.u_rows.resize(w * n, 0.0);
    for i in 0..n {
        for c in i..(i + w).min(n) {
            lu.u_rows[i * w + c - i] = lu.a[lu.at(i, c)];
        }
    }
    true
}

/// Solve with the factors of [`band_lu_factor`], in place: the row swaps
/// and the multipliers column by column, then `U` (bandwidth `ml + mu`)
/// backwards. `O(n·(2ml + mu))`.
pub(crate) fn band_lu_solve(lu: &Band, piv: &[usize], b: &mut [f64]) {
    let (n, ml, kv) = (lu.n, lu.ml, lu.ml + lu.mu);
    for j in 0..n {
        let p = piv[j];
        if p != j {
            b.swap(j, p);
        }
        let bj = b[j];
        if bj != 0.0 {
            let (d, km) = (lu.at(j, j), ml.min(n - 1 - j));
            for (x, &l) in b[j + 1..=j + km].iter_mut().zip(&lu.a[d + 1..=d + km]) {
                *x -= l * bj;
            }
        }
    }
    // row by row, the products subtracted from the left (as the dense solve)
    let w = kv + 1;
    for (i, row) in lu.u_rows.chunks_exact(w).enumerate().rev() {
        let rest = &b[i + 1..(i + w).min(n)];
        let v = row[1..].iter().zip(rest).fold(b[i], |v, (&u, &x)| v - u * x);
        b[i] = v / row[0];
    }
}

/// The linear algebra of one Rosenbrock run: the Jacobian, `∂f/∂t`, the LU
/// factors of `G`, and two scratch vectors for the difference quotients.
pub(crate) struct Linearization<N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    jac: OMatrix<f64, N, N>,
    /// LU factors of G (in place) and the row permutation.
    lu: OMatrix<f64, N, N>,
    piv: Vec<usize>,
    /// `∂f/∂t` at the point of the Jacobian (forward difference).
    pub(crate) dfdt: State<N>,
    /// Where the Jacobian was taken (reused on a retry from there).
    jac_at: Option<(f64, State<N>)>,
    y: State<N>,
    fy: State<N>,
    /// The declared band `(ml, mu)` of the current Jacobian, clipped to the
    /// state; `None`: dense (no band declared, or a constrained mode, or a
    /// model Jacobian with entries outside it).
    band: Option<(usize, usize)>,
    /// The current Jacobian in band storage (when `band` is set).
    jac_band: Band,
    /// The band LU factors of `G` (when `band` is set).
    lu_band: Band,
    /// Forward-difference steps of the columns of one color.
    deltas: Vec<f64>,
    /// The first non-finite entry `(row, column)` of the current Jacobian
    /// (the model's own, or a difference quotient of finite fields).
    pub(crate) bad_jacobian: Option<(usize, usize)>,
    pub(crate) jacobians: usize,
    pub(crate) factorizations: usize,
}

impl<N: Dim> Linearization<N>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// Zero matrices and vectors of dimension `n` (once per run).
    pub(crate) fn new(n: N) -> Self {
        let [dfdt, y, fy] = work(n);
        Linearization {
            jac: OMatrix::<f64, N, N>::zeros_generic(n, n),
            lu: OMatrix::<f64, N, N>::zeros_generic(n, n),
            piv: vec![0; n.value()],
            dfdt,
            jac_at: None,
            y,
            fy,
            band: None,
            jac_band: Band::default(),
            lu_band: Band::default(),
            deltas: Vec::new(),
            bad_jacobian: None,
            jacobians: 0,
            factorizations: 0,
        }
    }

    /// `J = ∂f/∂x` and `∂f/∂t` at `(t, x)` with `f0 = f(t, x)`: the model's
    /// The kept Jacobian is not the field's any more (see
    /// [`Scheme::forget`](super::Scheme::forget)): the next attempt forms
    /// it again, with the band decided in the new mode.
    pub(crate) fn forget(&mut self) {
        self.jac_at = None;
    }

    /// Jacobian when it gives one, else forward differences (n evaluations,
    /// or `ml + mu + 1` colored ones with a declared band), and `∂f/∂t` by
    /// one forward difference. Kept when a rejected step is retried from
    /// the same point.
    pub(crate) fn jacobian<M: Model<N = N>>(&mut self, f: &mut Field<'_, M>, t: f64, x: &State<N>, f0: &State<N>) {
        if let Some((tj, xj)) = &self.jac_at {
            if *tj == t && xj == x {
                return;
            }
        }
        self.jacobians += 1;
        let n = x.len();
        // the band is the model's field's: off a sliding surface or a
        // closed contact only
        self.band = if f.mode.any_constrained() || n == 0 {
            None
        } else {
            f.model.jacobian_bandwidth().map(|(ml, mu)| (ml.min(n - 1), mu.min(n - 1)))
        };
        let analytic = f.jacobian(t, x, &mut self.jac);
        if analytic {
            if let Some((ml, mu)) = self.band {
                // a model Jacobian with a nonzero outside its declared band
                // is factored densely: a wrong declaration costs time only
                let outside = (0..n).any(|j| (0..n).any(|i| (i + mu < j || j + ml < i) && self.jac[(i, j)] != 0.0));
                if outside {
                    self.band = None;
                } else {
                    self.jac_band.reset(n, ml, mu, 0);
                    for j in 0..n {
                        for i in self.jac_band.rows(j) {
                            let k = self.jac_band.at(i, j);
                            self.jac_band.a[k] = self.jac[(i, j)];
                        }
                    }
                }
            }
            self.bad_jacobian =
                (0..n).flat_map(|j| (0..n).map(move |i| (i, j))).find(|&(i, j)| !self.jac[(i, j)].is_finite());
        } else if let Some((ml, mu)) = self.band {
            self.colored_differences(f, t, x, f0, ml, mu);
        } else {
            self.dense_differences(f, t, x, f0);
        }
        let dt = (f64::EPSILON * t.abs().max(1e-5)).sqrt();
        f.eval(t + dt, x, &mut self.fy);
        for i in 0..n {
            self.dfdt[i] = (self.fy[i] - f0[i]) / dt;
        }
        match &mut self.jac_at {
            Some((tj, xj)) => {
                *tj = t;
                xj.copy_from(x);
            }
            None => self.jac_at = Some((t, x.clone())),
        }
    }

    /// The forward-difference step of component `x_j`.
    #[inline(always)]
    fn delta(xj: f64) -> f64 {
        (f64::EPSILON * xj.abs().max(1e-5)).sqrt()
    }

    /// Dense forward differences: `n` evaluations, column by column.
    fn dense_differences<M: Model<N = N>>(&mut self, f: &mut Field<'_, M>, t: f64, x: &State<N>, f0: &State<N>) {
        let n = x.len();
        self.y.copy_from(x);
        // a non-finite field at a perturbed state is the field's fault
        // (a non-finite derivative); anything else non-finite in J is J's
        let mut field_fault = false;
        for j in 0..n {
            let delta = Self::delta(x[j]);
            self.y[j] = x[j] + delta;
            f.eval(t, &self.y, &mut self.fy);
            field_fault |= self.fy.iter().any(|v| !v.is_finite());
            for i in 0..n {
                self.jac[(i, j)] = (self.fy[i] - f0[i]) / delta;
            }
            self.y[j] = x[j];
        }
        self.bad_jacobian = if field_fault {
            None
        } else {
            (0..n).flat_map(|j| (0..n).map(move |i| (i, j))).find(|&(i, j)| !self.jac[(i, j)].is_finite())
        };
    }

    /// Colored forward differences in the band `(ml, mu)`: `w = ml + mu + 1`
    /// evaluations, evaluation `c` perturbing every column `j ≡ c mod w` by
    /// its own step. Row `i` reads only columns `i − ml ..= i + mu`, one of
    /// each color, so each quotient is the one a dense column-by-column
    /// difference computes (the same field value of row `i`, bit for bit,
    /// when the field's row reads only its band).
    fn colored_differences<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        t: f64,
        x: &State<N>,
        f0: &State<N>,
        ml: usize,
        mu: usize,
    ) {
        let n = x.len();
        let w = (ml + mu + 1).min(n);
        self.jac_band.reset(n, ml, mu, 0);
        self.deltas.resize(n, 0.0);
        self.y.copy_from(x);
        let mut field_fault = false;
        for c in 0..w {
            for j in (c..n).step_by(w) {
                self.deltas[j] = Self::delta(x[j]);
                self.y[j] = x[j] + self.deltas[j];
            }
            f.eval(t, &self.y, &mut self.fy);
            field_fault |= self.fy.iter().any(|v| !v.is_finite());
            for j in (c..n).step_by(w) {
                for i in self.jac_band.rows(j) {
                    let k = self.jac_band.at(i, j);
                    self.jac_band.a[k] = (self.fy[i] - f0[i]) / self.deltas[j];
                }
                self.y[j] = x[j];
            }
        }
        self.bad_jacobian = if field_fault {
            None
        } else {
            (0..n).flat_map(|j| self.jac_band.rows(j).map(move |i| (i, j))).find(|&(i, j)| {
                let k = self.jac_band.at(i, j);
                !self.jac_band.a[k].is_finite()
            })
        };
    }

    /// Factor `G = I/(hγ) − J` (one LU, counted). False if singular.
    pub(crate) fn factor(&mut self, h_gamma: f64) -> bool {
        self.factorizations += 1;
        if let Some((ml, mu)) = self.band {
            let (jb, lu) = (&self.jac_band, &mut self.lu_band);
            let n = jb.n;
            lu.reset(n, ml, mu, ml);
            for j in 0..n {
                for i in jb.rows(j) {
                    let k = lu.at(i, j);
                    lu.a[k] = -jb.a[jb.at(i, j)];
                }
                let d = lu.at(j, j);
                lu.a[d] += 1.0 / h_gamma;
            }
            return band_lu_factor(lu, &mut self.piv);
        }
        let n = self.jac.nrows();
        self.lu.copy_from(&self.jac);
        self.lu.neg_mut();
        for i in 0..n {
            self.lu[(i, i)] += 1.0 / h_gamma;
        }
        lu_factor(&mut self.lu, &mut self.piv)
    }

    /// `rhs ← G⁻¹ rhs` with the last factors; false if the result is not
    /// finite.
    pub(crate) fn solve(&self, rhs: &mut State<N>) -> bool {
        if self.band.is_some() {
            band_lu_solve(&self.lu_band, &self.piv, rhs.as_mut_slice());
        } else {
            lu_solve(&self.lu, &self.piv, rhs);
        }
        rhs.iter().all(|v| v.is_finite())
    }
}
