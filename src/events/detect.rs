//! Stage 1, detection: does a guard change sign inside the accepted step,
//! and between which two step fractions θ?
//!
//! Every watched guard is examined on **every** step (there is no
//! heuristic that decides a step is safe to skip). The guard's trace along
//! the step is `g(θ) = side·h(t(θ), p(θ))` with `p` the dense output and
//! `side` the guard's current side, so that `g ≥ 0` is the old side.
//!
//! - **Affine guards** ([`affine_zero`]): `g` is a polynomial in θ, and its
//!   first descent through zero is isolated exactly in the Bernstein basis.
//!   Guarantee: no zero of the composed polynomial is missed, at any
//!   tolerance and step size.
//! - **Other guards** ([`traced_zero`]): the Hermite enclosure. On a piece
//!   `[a, b]` of the step the cubic Hermite model `H` of `g` is built from
//!   the values and θ-derivatives at both ends (at the step's ends the
//!   derivative is the guard's rate along the field, which costs nothing
//!   new) and compared with `g` at the midpoint. For `g ∈ C⁴` the
//!   interpolation error is `g⁗(ξ)/4!·(θ−a)²(θ−b)²`, so with the midpoint
//!   discrepancy `e` it is `16·e·s²(1−s)²` if `g⁗` is constant on the
//!   piece. The piece is cleared when `H − 2·16·(e + rounding)·s²(1−s)²`
//!   has nonnegative Bernstein coefficients: then `g ≥ 0` on it unless
//!   `g⁗` varies by more than a factor of 2 across it. Otherwise it is
//!   halved, left half first, down to 2⁻³⁰ of the step (of the resolution,
//!   under `guard_resolution`) and at most [`MAX_TRACE_SAMPLES`] samples per
//!   guard and step below the resolution. Pieces longer than the resolution
//!   are always halved, up to [`MAX_RESOLUTION_SAMPLES`] samples; past that
//!   the scan stops with [`TraceStop::Budget`] at the point up to which it
//!   resolved the guard. The first sample found on the new side ends the
//!   scan with a bracket.
//!
//! What is not guaranteed for non-affine guards: a pair of zeros on a
//! piece where the guard's fourth derivative along the flow changes by
//! more than 2× (a feature much shorter than the piece that the midpoint
//! sample does not see), or closer together than 2⁻³⁰ of a step.

use super::locate::{Bracket, GuardPoly, bracket};
use crate::integration::dense::nested_eval;
use crate::options::MAX_RESOLUTION_SAMPLES;

/// Bracket width in θ at which a zero counts as located: 4 ulp of 1, or
/// 4 ulp of the event's time where that is finer (see [`theta_tolerance`]).
pub(crate) const THETA_TOL: f64 = 4.0 * f64::EPSILON;

/// The bracket tolerance in θ for a step `[ta, ta + h]`: `4ε` (in time
/// `4ε·h`, finer than `t`'s own resolution once `|t| > h`), or `4 ulp` of
/// the bracket's time where that is finer (a step much longer than `|t|`).
pub(crate) fn theta_tolerance(ta: f64, h: f64) -> impl Fn(f64, f64) -> f64 {
    move |a, b| {
        let t = (ta + a * h).abs().max((ta + b * h).abs());
        (4.0 * f64::EPSILON * t / h).clamp(f64::MIN_POSITIVE, THETA_TOL)
    }
}

/// Deepest halving of a step by the enclosure test (below the requested
/// resolution, if there is one).
const MAX_TRACE_DEPTH: u32 = 30;

/// Most samples of one guard in one step by the enclosure test.
pub(crate) const MAX_TRACE_SAMPLES: usize = 1024;

/// Safety factor on the midpoint discrepancy (how much the fourth
/// derivative may vary across a piece).
const ENCLOSURE_SAFETY: f64 = 2.0;

/// How far the end slopes may move the guard over a cleared piece, in
/// units of its largest sampled value.
const SLOPE_RESOLUTION: f64 = 4.0;

/// Widest window (fraction of a piece) between the enclosure bands'
/// crossings in which the first zero is bracketed.
const BAND_WINDOW: f64 = 0.125;

/// First zero of an affine guard on `[th0, 1]`: `r` are the nested
/// dense-output coefficients of `side·∇h·p`, `ga = g(0)` (exact), `gb`
/// the model's value at θ = 1. With the bracket, the end of the piece on
/// which the Bernstein isolation proved that zero the only one: the next
/// zero lies past it (where a search on the other side resumes: the
/// interpolant's rounding near a zero of small slope can read as an
/// immediate return). `Err(θ)` if a value is NaN.
pub(crate) fn affine_zero(
    r: &[f64],
    ga: f64,
    gb: f64,
    th0: f64,
    tol: &impl Fn(f64, f64) -> f64,
) -> Result<Option<(Bracket, f64)>, f64> {
    // Exact quick exclusion without the expansion: in the nested form every
    // multiplier θ, 1 − θ lies in [0, 1], so |g(θ) − g(0)| ≤ Σ_{k≥1} |r_k|.
    // A guard farther from its surface than that cannot reach it (most
    // steps of most guards: a long chain pays O(1) per guard and step).
    let reach: f64 = r[1..].iter().map(|v| v.abs()).sum();
    if th0 <= 0.0 && gb >= 0.0 && ga > reach * (1.0 + 1e-12) + f64::MIN_POSITIVE {
        return Ok(None);
    }
    let p = GuardPoly::from_nested(r, ga - r[0]);
    // roots are isolated on the monomial expansion, values for the
    // bracketing come from the nested form (fewer roundings: the located
    // zero is that of the interpolant to a few ulp)
    let d = ga - r[0];
    let g = |th: f64| {
        if th >= 1.0 {
            gb
        } else if th <= 0.0 {
            ga
        } else {
            d + nested_eval(th, r.iter().copied())
        }
    };
    let piece = match p.first_descent_from(th0) {
        Some(piece) => piece,
        // the polynomial stays on the old side but the model's end value
        // is past the surface (rounding at a zero within ulps of the end)
        None if gb < 0.0 => (th0, 1.0),
        None => return Ok(None),
    };
    let (lo, hi) = widen(piece.0, piece.1, th0, &g);
    let (glo, ghi) = (g(lo), g(hi));
    if glo.is_nan() || ghi.is_nan() {
        return Err(lo);
    }
    if !(glo >= 0.0 && ghi < 0.0) {
        return Ok(None);
    }
    let br = bracket(lo, glo, hi, ghi, tol, g)?;
    Ok(Some((br, piece.1.max(br.after))))
}

/// Widen `[lo, hi]` inside `[th0, 1]` until `g(lo) ≥ 0 > g(hi)` (the
/// Bernstein pieces are exact, their Horner values may round the other way).
fn widen(mut lo: f64, mut hi: f64, th0: f64, g: &impl Fn(f64) -> f64) -> (f64, f64) {
    for _ in 0..60 {
        let ok_lo = g(lo) >= 0.0;
        let ok_hi = g(hi) < 0.0;
        if ok_lo && ok_hi {
            break;
        }
        if !ok_lo {
            lo = th0 + 0.5 * (lo - th0);
            if lo - th0 < 1e-300 {
                lo = th0;
            }
        }
        if !ok_hi {
            hi = 1.0 - 0.5 * (1.0 - hi);
            if 1.0 - hi < 1e-300 {
                hi = 1.0;
            }
        }
    }
    (lo, hi)
}

/// A piece of the step with the trace's values and θ-derivatives at its ends.
#[derive(Debug, Clone, Copy)]
struct Piece {
    a: f64,
    ga: f64,
    da: f64,
    b: f64,
    gb: f64,
    db: f64,
    depth: u32,
}

/// Why [`traced_zero`] stopped without an answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum TraceStop {
    /// `g` is NaN at this θ.
    NonFinite(f64),
    /// The requested resolution needs more than [`MAX_RESOLUTION_SAMPLES`]
    /// samples: the guard is resolved on `[th0, θ]` only.
    Budget(f64),
}

/// The outcome of [`traced_zero`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Trace {
    /// The zero's bracket, if the guard reaches the other side.
    pub(crate) zero: Option<Bracket>,
    /// Samples of `g` taken.
    pub(crate) evals: usize,
}

/// First zero of a non-affine guard's trace `g` on `[th0, 1]` by the
/// Hermite enclosure (see the module docs). `g0, d0` are `g` and `dg/dθ`
/// at `th0`, `g1, d1` at 1; no cleared piece is wider than `max_width`
/// (θ units: the run's guard resolution over the step length, or ∞).
/// `Err(NonFinite(θ))` if `g` is NaN somewhere, `Err(Budget(θ))` if the
/// resolution would take more than [`MAX_RESOLUTION_SAMPLES`] samples.
// Over 100 lines: one loop over the enclosure's pieces (clear, split or
// bracket), read top to bottom against the module docs; split up, the
// piece's end values and slopes would be threaded through every helper.
#[allow(clippy::too_many_arguments)]
pub(crate) fn traced_zero(
    th0: f64,
    g0: f64,
    d0: f64,
    g1: f64,
    d1: f64,
    max_width: f64,
    tol: &impl Fn(f64, f64) -> f64,
    mut g: impl FnMut(f64) -> f64,
) -> Result<Trace, TraceStop> {
    let mut evals = 0usize;
    // the 2⁻³⁰ depth limit counts below the resolution: reaching the
    // resolution itself takes log2(1/max_width) halvings of the step
    let mut depth_limit = MAX_TRACE_DEPTH;
    let mut w_at_depth = 1.0;
    while w_at_depth > max_width && w_at_depth > 0.0 {
        w_at_depth *= 0.5;
        depth_limit += 1;
    }
    // The piece examined next: the whole step first, then after a split
    // the left half; only right halves wait on the stack (left first), so
    // a guard cleared on its first piece never touches it.
    let mut next = Some(Piece { a: th0, ga: g0, da: d0, b: 1.0, gb: g1, db: d1, depth: 0 });
    let mut stack: Option<PieceStack> = None;
    let mut found: Option<(f64, f64, f64, f64)> = None;
    while let Some(p) = next.take().or_else(|| stack.as_mut().and_then(PieceStack::pop)) {
        let w = p.b - p.a;
        let m = p.a + 0.5 * w;
        if !(m > p.a && m < p.b) {
            if p.gb < 0.0 {
                found = Some((p.a, p.ga, p.b, p.gb));
                break;
            }
            continue;
        }
        let above_resolution = w > max_width;
        if above_resolution && evals + 3 > MAX_RESOLUTION_SAMPLES {
            // everything left of this piece is resolved (left first)
            return Err(TraceStop::Budget(p.a));
        }
        let gm = g(m);
        evals += 1;
        if gm.is_nan() {
            return Err(TraceStop::NonFinite(m));
        }
        // cubic Hermite on s ∈ [0, 1] with slopes scaled to the piece
        let (s0, s1) = (p.da * w, p.db * w);
        let h_mid = 0.5 * (p.ga + p.gb) + 0.125 * (s0 - s1);
        let discrepancy = (gm - h_mid).abs();
        let g_size = p.ga.abs().max(p.gb.abs()).max(gm.abs());
        // A piece resolves the guard when its end slopes change the guard by
        // at most a few times its size over the piece (else a fast
        // oscillation can alias the three samples into a smooth-looking
        // one), its Hermite model is good at the midpoint, and it is no
        // longer than the requested resolution.
        let resolved =
            s0.abs().max(s1.abs()) <= SLOPE_RESOLUTION * g_size && discrepancy <= 0.25 * g_size && w <= max_width;
        let at_limit = !above_resolution && (p.depth >= depth_limit || evals + 3 > MAX_TRACE_SAMPLES);
        let noise = 8.0 * f64::EPSILON * g_size;
        let bound = 16.0 * ENCLOSURE_SAFETY * (discrepancy + noise);
        if gm < 0.0 || p.gb < 0.0 {
            if at_limit {
                found = Some(if gm < 0.0 { (p.a, p.ga, m, gm) } else { (p.a, p.ga, p.b, p.gb) });
                break;
            }
            // A sign change on the piece. Its first zero lies where the
            // enclosure's band crosses the surface: after the lower band's
            // first negative point s_L (g ≥ 0 before it) and before the upper
            // band's s_U (g < 0 there). Once that window is narrow it holds
            // the first zero alone, up to an excursion shallower than the
            // band; otherwise the piece is halved.
            if gm >= 0.0 && resolved {
                let (lower, upper) = enclosure(p.ga, s0, p.gb, s1, bound);
                if let (Some(sl), Some(su)) = (lower.first_negative(), upper.first_negative()) {
                    if su >= sl && su - sl <= BAND_WINDOW {
                        let (tl, tu) = (p.a + sl * w, p.a + su * w);
                        let (gl, gu) = (if sl > 0.0 { g(tl) } else { p.ga }, g(tu));
                        evals += 2;
                        if gl.is_nan() || gu.is_nan() {
                            return Err(TraceStop::NonFinite(tl));
                        }
                        if gl >= 0.0 && gu < 0.0 {
                            found = Some((tl, gl, tu, gu));
                            break;
                        }
                    }
                }
            }
        } else {
            if resolved && lower_band_nonnegative(p.ga, s0, p.gb, s1, bound) {
                continue;
            }
            // the budget bounds the work on touches and plateaus; it never
            // stops the halving down to the requested resolution
            if at_limit {
                continue;
            }
        }
        // the trace's slope at the midpoint, by a central difference in θ
        let delta = (1e-4 * w).max(THETA_TOL);
        let (mp, mn) = ((m + delta).min(p.b), (m - delta).max(p.a));
        let (gp, gn) = (g(mp), g(mn));
        evals += 2;
        if gp.is_nan() || gn.is_nan() {
            return Err(TraceStop::NonFinite(m));
        }
        let dm = (gp - gn) / (mp - mn);
        // the first zero lies in the left half if the midpoint is past the
        // surface; otherwise the right half waits on the stack, left first
        if gm >= 0.0 {
            stack.get_or_insert_with(PieceStack::new).push(Piece {
                a: m,
                ga: gm,
                da: dm,
                b: p.b,
                gb: p.gb,
                db: p.db,
                depth: p.depth + 1,
            });
        }
        next = Some(Piece { a: p.a, ga: p.ga, da: p.da, b: m, gb: gm, db: dm, depth: p.depth + 1 });
    }
    let Some((lo, glo, hi, ghi)) = found else {
        return Ok(Trace { zero: None, evals });
    };
    let mut n = 0;
    let br = bracket(lo, glo, hi, ghi, tol, |th| {
        n += 1;
        g(th)
    })
    .map_err(TraceStop::NonFinite)?;
    Ok(Trace { zero: Some(br), evals: evals + n })
}

/// Is the lower band `H − bound·s²(1−s)²` of a piece nonnegative
/// (Bernstein certificate)?
pub(crate) fn cleared(g0: f64, s0: f64, g1: f64, s1: f64, bound: f64) -> bool {
    lower_band_nonnegative(g0, s0, g1, s1, bound)
}

/// Relative margin by which [`far_from_surface`] must hold, in units of the
/// sizes that enter the band's Bernstein coefficients: far above the
/// rounding of their computation (a few ε), so that whenever the shortcut
/// clears a piece the full certificate clears it too.
const FAR_MARGIN: f64 = 1e-9;

/// The Bernstein certificate of the lower band `H − bound·s²(1−s)²`,
/// decided in O(1) when the band is far from zero.
///
/// `H`'s cubic Bernstein coefficients are `g0, g0 + s0/3, g1 − s1/3, g1`;
/// raised to degree 4 each coefficient is a convex combination of them,
/// and `s²(1−s)² = B₂⁴/6` (Bernstein coefficients `0, 0, 1/6, 0, 0`). So
/// every quartic coefficient of the band is at least
/// `min(g0, g0 + s0/3, g1 − s1/3, g1) − bound/6`: when that is positive
/// (by [`FAR_MARGIN`]) the certificate holds without the basis change.
/// Otherwise the full certificate decides, so the answer is the one the
/// Bernstein coefficients give, whichever way it is computed.
fn lower_band_nonnegative(g0: f64, s0: f64, g1: f64, s1: f64, bound: f64) -> bool {
    far_from_surface(g0, s0, g1, s1, bound) || enclosure(g0, s0, g1, s1, bound).0.bernstein_nonnegative()
}

/// The O(1) sufficient condition of [`lower_band_nonnegative`].
#[inline]
fn far_from_surface(g0: f64, s0: f64, g1: f64, s1: f64, bound: f64) -> bool {
    let least = g0.min(g0 + s0 / 3.0).min(g1 - s1 / 3.0).min(g1);
    let scale = g0.abs() + g1.abs() + s0.abs() + s1.abs() + bound.abs();
    least - bound / 6.0 > FAR_MARGIN * scale
}

/// The pieces of [`traced_zero`] that wait (right halves, left first):
/// on the call's own stack up to [`INLINE_PIECES`] deep, on the heap
/// beyond (a depth the enclosure reaches only on a touch or a plateau
/// resolved to 2⁻³⁰ of a step, or under a guard resolution far finer than
/// the step), so that detection allocates nothing. Built only when a piece
/// is first split: a guard cleared on the whole step never builds it.
struct PieceStack {
    inline: [Piece; INLINE_PIECES],
    len: usize,
    spill: Vec<Piece>,
}

/// Pieces [`PieceStack`] keeps without allocating: one per halving level
/// (only right halves wait), more than the 30 levels of the depth limit.
const INLINE_PIECES: usize = 40;

impl PieceStack {
    fn new() -> Self {
        const EMPTY: Piece = Piece { a: 0.0, ga: 0.0, da: 0.0, b: 0.0, gb: 0.0, db: 0.0, depth: 0 };
        PieceStack { inline: [EMPTY; INLINE_PIECES], len: 0, spill: Vec::new() }
    }

    fn push(&mut self, p: Piece) {
        if self.len < INLINE_PIECES {
            self.inline[self.len] = p;
            self.len += 1;
        } else {
            self.spill.push(p);
        }
    }

    fn pop(&mut self) -> Option<Piece> {
        if let Some(p) = self.spill.pop() {
            return Some(p);
        }
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        Some(self.inline[self.len])
    }
}

/// The enclosure of a piece: `H(s) ∓ bound·s²(1−s)²`, with `H` the cubic
/// Hermite with end values `g0, g1` and end slopes `s0, s1` (per unit of s).
fn enclosure(g0: f64, s0: f64, g1: f64, s1: f64, bound: f64) -> (GuardPoly, GuardPoly) {
    // H = g0 + s0 s + a2 s² + a3 s³; s²(1−s)² = s² − 2s³ + s⁴
    let a2 = 3.0 * (g1 - g0) - 2.0 * s0 - s1;
    let a3 = 2.0 * (g0 - g1) + s0 + s1;
    let band = |sign: f64| {
        let b = sign * bound;
        GuardPoly::from_monomials(&[g0, s0, a2 - b, a3 + 2.0 * b, -b])
    };
    (band(1.0), band(-1.0))
}

/// Where the sliding conditions first fail inside a step.
pub(crate) struct ExitScan {
    /// The first sample interval `(lo, hi)` in θ on which a surface's
    /// multiplier leaves `[−1, 1]` or its attractivity reaches zero; every
    /// surface (index in the sliding list) that does is in
    /// [`ExitScratch::out`].
    pub(crate) first: Option<(f64, f64)>,
    /// Largest change of any multiplier over the step (for the step cap).
    pub(crate) variation: f64,
}

/// The work of [`exit_along_step`], kept by its caller so that its room
/// stays from step to step: the samples in θ order (θ and the offset of
/// its `[λ.., A..]` in `values`), the samples' values one after the other,
/// one sample being taken, and the surfaces that fail first.
#[derive(Default)]
pub(crate) struct ExitScratch {
    pts: Vec<(f64, usize)>,
    values: Vec<f64>,
    sample: Vec<f64>,
    /// The surfaces (indices in the sliding list) that fail in
    /// [`ExitScan::first`].
    pub(crate) out: Vec<usize>,
}

impl ExitScratch {
    /// Store a sample of `2k` values; its offset.
    fn keep(values: &mut Vec<f64>, sample: &[f64], k: usize) -> usize {
        let off = values.len();
        values.extend((0..2 * k).map(|j| sample.get(j).copied().unwrap_or(f64::NAN)));
        off
    }
}

/// A margin that is negative or NaN: the condition it measures fails.
fn fails(margin: f64) -> bool {
    margin.is_nan() || margin < 0.0
}

/// The sliding condition of surface `a` from a sample `[λ_0.., A_0..]` of
/// `k` surfaces: `≥ 0` while it slides (multiplier inside its bound and
/// the surface attracting), `< 0` once it does not. The attractivity is
/// scaled by its value `a_ref` at the step start, so both parts are O(1).
pub(crate) fn sliding_margin(sample: &[f64], k: usize, a: usize, a_ref: f64) -> f64 {
    margin_of(sample[a], sample[k + a], a_ref)
}

/// [`sliding_margin`] of one surface from its multiplier `lam` and
/// attractivity `attract`.
pub(crate) fn margin_of(lam: f64, attract: f64, a_ref: f64) -> f64 {
    let attract = attract / a_ref.abs().max(f64::MIN_POSITIVE);
    (1.0 - lam.abs()).min(attract)
}

/// Sample the sliding conditions along the step: the midpoint first, then,
/// where a midpoint departs from the straight line between its neighbours
/// by more than 0.02 (the multiplier bends), both halves again, down to
/// 1/64 of the step; and halving regardless until no two samples are more
/// than `max_width` apart (θ units: the run's guard resolution over the
/// step length, or ∞), so that an excursion longer than that holds a
/// sample. A multiplier that is linear in time (a block stuck under a
/// steadily growing spring force) costs one sample per step.
/// `at(θ, out)` writes `[λ.., A..]`; `start`, `end` are the samples at θ = 0, 1;
/// `margin(sample, a)` is surface `a`'s condition (`≥ 0` while it holds:
/// [`sliding_margin`] for sliding, the multiplier itself for a contact).
pub(crate) fn exit_along_step(
    k: usize,
    margin: impl Fn(&[f64], usize) -> f64,
    start: &[f64],
    end: &[f64],
    max_width: f64,
    at: &mut impl FnMut(f64, &mut Vec<f64>),
    work: &mut ExitScratch,
) -> ExitScan {
    const BEND: f64 = 0.02;
    const MAX_DEPTH: usize = 6;
    // Pushes the samples strictly inside (lo, hi), depth-first and left to
    // right, so the samples stay in order (each a θ and the offset of its
    // values in `w.values`).
    fn refine(
        k: usize,
        lo: (f64, usize),
        hi: (f64, usize),
        depth: usize,
        max_width: f64,
        w: &mut ExitScratch,
        at: &mut impl FnMut(f64, &mut Vec<f64>),
    ) {
        let tm = 0.5 * (lo.0 + hi.0);
        at(tm, &mut w.sample);
        let off = ExitScratch::keep(&mut w.values, &w.sample, k);
        let v = &w.values;
        let bend = (0..k).map(|a| (v[off + a] - 0.5 * (v[lo.1 + a] + v[hi.1 + a])).abs()).fold(0.0, f64::max);
        let mid = (tm, off);
        // (the halves are at least 2⁻⁵² wide: a resolution finer than the
        // clock's ends with the midpoint equal to an end)
        let too_wide = 0.5 * (hi.0 - lo.0) > max_width && tm > lo.0 && tm < hi.0;
        if (bend > BEND && depth < MAX_DEPTH) || too_wide {
            refine(k, lo, mid, depth + 1, max_width, w, at);
            w.pts.push(mid);
            refine(k, mid, hi, depth + 1, max_width, w, at);
        } else {
            w.pts.push(mid);
        }
    }
    work.pts.clear();
    work.values.clear();
    work.out.clear();
    let first = ExitScratch::keep(&mut work.values, if start.len() == 2 * k { start } else { end }, k);
    let last = ExitScratch::keep(&mut work.values, end, k);
    work.pts.push((0.0, first));
    refine(k, (0.0, first), (1.0, last), 0, max_width, work, at);
    work.pts.push((1.0, last));
    let (pts, values) = (&work.pts, &work.values);
    let mut variation: f64 = 0.0;
    for a in 0..k {
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(values[p.1 + a]), hi.max(values[p.1 + a])));
        variation = variation.max(hi - lo);
    }
    for w in pts.windows(2) {
        let sample = &values[w[1].1..w[1].1 + 2 * k];
        work.out.extend((0..k).filter(|&a| fails(margin(sample, a))));
        if !work.out.is_empty() {
            return ExitScan { first: Some((w[0].0, w[1].0)), variation };
        }
    }
    ExitScan { first: None, variation }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: fn(f64, f64) -> f64 = |_, _| THETA_TOL;

    /// Exact θ-derivative of a test trace by a central difference.
    fn slope(g: &impl Fn(f64) -> f64, th: f64) -> f64 {
        let d = 1e-6;
        (g(th + d) - g(th - d)) / (2.0 * d)
    }

    #[test]
    fn affine_double_dip_inside_one_step_is_found() {
        // side·h = (θ − 0.3)(θ − 0.31) + tiny: positive at both ends and
        // moving away at the start: the kind of step a rate test skips
        // 0.093 − 0.61θ + θ²
        let p = GuardPoly::from_monomials(&[0.093, -0.61, 1.0]);
        let (a, b) = p.first_descent().expect("two roots at 0.3 and 0.31");
        assert!(a <= 0.3 && (0.3..0.31).contains(&b));
    }

    #[test]
    fn hermite_enclosure_finds_a_dip_near_the_step_end() {
        // g = (θ − 0.97)² − 1e-4 on [0, 1]: positive at both ends
        let g = |th: f64| (th - 0.97).powi(2) - 1e-4;
        let tr = traced_zero(0.0, g(0.0), slope(&g, 0.0), g(1.0), slope(&g, 1.0), f64::INFINITY, &TOL, g).unwrap();
        let z = tr.zero.expect("dip found").zero();
        assert!((z - 0.96).abs() < 1e-12, "{z}");
    }

    #[test]
    fn hermite_enclosure_resolves_fast_oscillation() {
        // sin(50·10θ) over one step of length 10: the first zero after θ = 0.001
        let g = |th: f64| (500.0 * th + 0.5).sin();
        let tr = traced_zero(0.0, g(0.0), slope(&g, 0.0), g(1.0), slope(&g, 1.0), f64::INFINITY, &TOL, g).unwrap();
        let z = tr.zero.expect("zero found").zero();
        let exact = (std::f64::consts::PI - 0.5) / 500.0;
        assert!((z - exact).abs() < 1e-14, "{z} vs {exact}");
        println!("{} samples", tr.evals);
    }

    #[test]
    fn hermite_enclosure_clears_a_far_guard_with_one_sample() {
        let g = |th: f64| 2.0 + (3.0 * th).sin();
        let tr = traced_zero(0.0, g(0.0), slope(&g, 0.0), g(1.0), slope(&g, 1.0), f64::INFINITY, &TOL, g).unwrap();
        assert_eq!(tr.zero, None);
        assert_eq!(tr.evals, 1);
    }

    #[test]
    fn a_guard_on_its_surface_is_cleared_and_a_touch_costs_bounded_work() {
        let zero = |_th: f64| 0.0;
        let tr = traced_zero(0.0, 0.0, 0.0, 0.0, 0.0, f64::INFINITY, &TOL, zero).unwrap();
        assert_eq!(tr.zero, None);
        let touch = |th: f64| (th - 0.4).powi(2);
        let tr = traced_zero(
            0.0,
            touch(0.0),
            slope(&touch, 0.0),
            touch(1.0),
            slope(&touch, 1.0),
            f64::INFINITY,
            &TOL,
            touch,
        )
        .unwrap();
        assert_eq!(tr.zero, None);
        assert!(tr.evals <= MAX_TRACE_SAMPLES);
    }

    #[test]
    fn nan_in_the_trace_is_reported() {
        let g = |th: f64| if th > 0.45 && th < 0.55 { f64::NAN } else { 1.0 };
        assert!(traced_zero(0.0, 1.0, 0.0, 1.0, 0.0, f64::INFINITY, &TOL, g).is_err());
    }
}
