//! The run's switching semantics, defined beside [`Mode`](super::Mode),
//! which reports it to the model ([`Mode::semantics`](super::Mode::semantics)).

/// How a run treats the `sgn` of the model's switching surfaces (guards of
/// kind [`GuardKind::Switching`](crate::GuardKind::Switching)) and its kinks:
/// exactly and event-driven, regularized by `tanh(h/ε)`, or naively as a
/// live sign. The semantics is a choice of the run, not of the model
/// ([`Options::semantics`](crate::Options::semantics)); the model can ask
/// which one it runs under ([`Mode::semantics`](crate::Mode::semantics)), so
/// that a set-valued law regularizes itself.
///
/// What each one does with a static friction bound `Fs > Fc`
/// ([`coulomb_force`](crate::elements::coulomb_force), `Friction::eval`):
///
/// - `Exact`: set-valued; a stuck contact holds any load up to `Fs` and
///   does not move; it breaks loose when the load reaches `Fs`.
/// - `Tanh(ε)`: no surface is ever sliding (stuck); the law becomes the
///   smooth stiction law [`coulomb_stiction_tanh`](crate::elements::coulomb_stiction_tanh),
///   which reaches `Fs` (to `1e-5·Fc`) at `|v| ≈ 6.1 ε` and tends to
///   `Fc·sgn(v)` away from it: a load up to `Fs` is held with a creep
///   `|v| < 6.11 ε`. With `Fs = Fc` it is exactly `Fc·tanh(v/ε)`.
/// - `Naive`: `Fc·sgn(v)` with the live sign; the static bound is dropped
///   (a live sign has no stuck state).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub enum Semantics {
    /// Event-driven and exact (default): modes frozen inside steps, events
    /// located on the dense output, Filippov sliding and sticking.
    #[default]
    Exact,
    /// Regularized: every `sgn`-type switching surface becomes `tanh(h/ε)`
    /// (regularized Coulomb friction `Fc·tanh(v/vs)` is `ε = vs`). Kinks are
    /// evaluated live; terminal and observer events are still located. No
    /// surface is ever sliding under this semantics: a set-valued law asks
    /// [`Mode::semantics`](crate::Mode::semantics) and uses its smooth
    /// regularization instead (static friction in
    /// [`coulomb_force`](crate::elements::coulomb_force) keeps its bound
    /// `Fs`, see above).
    Tanh(f64),
    /// Naive: `sgn(h)` evaluated live inside the RHS, no events for
    /// switching surfaces or kinks: what goes wrong without an event engine.
    Naive,
}
