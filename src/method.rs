//! The integration method a run uses: a plain enum, a leaf of the crate
//! (the schemes themselves are crate-private in `integration::method`).

use thiserror::Error;

/// The integration method of a run (see [`solve`](crate::solve) for an
/// example; the implicit [`Method::Ros4`] and [`Method::Rodas5P`] run
/// through [`solve_stiff`](crate::solve_stiff), see [`Method::is_implicit`]).
///
/// One spelling everywhere: [`Method::name`], [`Display`](std::fmt::Display),
/// serde and [`FromStr`](std::str::FromStr) use the short names `rk4`,
/// `dp5`, `dop853`, `ros4`, `rodas5p` (parsing is case-insensitive and also
/// takes `dopri5`, `rk45` and `rosenbrock`).
///
/// ```
/// use filippov::{Method, UnknownMethod};
/// assert_eq!("DP5".parse::<Method>(), Ok(Method::Dopri5));
/// assert_eq!(Method::Dopri5.name(), "dp5");
/// let e: UnknownMethod = "euler".parse::<Method>().unwrap_err();
/// assert_eq!(e.name, "euler");
/// assert_eq!(e.to_string(), "unknown method 'euler' (expected rk4, dp5, dop853, ros4 or rodas5p)");
/// assert_eq!(UnknownMethod::accepted(), ["rk4", "dp5", "dop853", "ros4", "rodas5p"]);
/// assert_eq!("Rodas5P".parse::<Method>(), Ok(Method::Rodas5P));
/// assert!(Method::Rodas5P.is_implicit() && !Method::Dop853.is_implicit());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "csv", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum Method {
    /// Classical fixed-step RK4 (needs `Options::fixed_step`), cubic Hermite dense output.
    #[cfg_attr(feature = "csv", serde(rename = "rk4"))]
    Rk4,
    /// Dormand–Prince 5(4), FSAL, 4th-order continuous extension (ode45, RK45).
    #[cfg_attr(feature = "csv", serde(rename = "dp5"))]
    Dopri5,
    /// Hairer's DOP853: 8th order, 5th and 3rd order error estimators, 7th-order dense output.
    #[cfg_attr(feature = "csv", serde(rename = "dop853"))]
    Dop853,
    /// L-stable 4-stage Rosenbrock method of order 4(3) for stiff problems
    /// (finite-difference Jacobian, LU per step, cubic Hermite dense output).
    /// Implicit: run it with [`solve_stiff`](crate::solve_stiff) (it needs
    /// `N × N` matrices, which [`solve`](crate::solve) does not require).
    #[cfg_attr(feature = "csv", serde(rename = "ros4"))]
    Ros4,
    /// `Rodas5P` (Steinebach 2023): 8-stage, L-stable, stiffly accurate
    /// Rosenbrock method of order 5 with an embedded order-4 error estimate
    /// and its own order-4 dense output, for stiff problems at tight
    /// tolerances. The model's Jacobian when it gives one
    /// ([`Model::jacobian`](crate::Model::jacobian)), else forward
    /// differences; an LU per step. Implicit: run it with
    /// [`solve_stiff`](crate::solve_stiff). Exact surfaces and contacts run
    /// as with every other method: its interpolant does not start a step
    /// with the field's slope, so the event engine reads a guard that
    /// departs from its surface at a step's start with the field's slope
    /// (docs/guarantees.md, "Rosenbrock methods").
    #[cfg_attr(feature = "csv", serde(rename = "rodas5p"))]
    Rodas5P,
}

impl Method {
    /// Short lower-case name (`rk4`, `dp5`, `dop853`, `ros4`, `rodas5p`), as serde and
    /// [`Display`](std::fmt::Display) spell it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Method::Rk4 => "rk4",
            Method::Dopri5 => "dp5",
            Method::Dop853 => "dop853",
            Method::Ros4 => "ros4",
            Method::Rodas5P => "rodas5p",
        }
    }

    /// Whether the method is implicit (a Rosenbrock method: [`Method::Ros4`],
    /// [`Method::Rodas5P`]). An implicit method needs `N × N` matrices and
    /// runs through [`solve_stiff`](crate::solve_stiff) /
    /// [`Run::new_stiff`](crate::Run::new_stiff); [`solve`](crate::solve)
    /// refuses it.
    #[must_use]
    pub fn is_implicit(self) -> bool {
        matches!(self, Method::Ros4 | Method::Rodas5P)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A method name [`Method`]'s `FromStr` does not know.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown method '{name}' (expected rk4, dp5, dop853, ros4 or rodas5p)")]
#[non_exhaustive]
pub struct UnknownMethod {
    /// The name asked for, as given.
    pub name: String,
}

impl UnknownMethod {
    /// The short names that parse (besides the aliases `dopri5`, `rk45`,
    /// `rosenbrock`).
    #[must_use]
    pub fn accepted() -> &'static [&'static str] {
        &["rk4", "dp5", "dop853", "ros4", "rodas5p"]
    }
}

impl std::str::FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Self, UnknownMethod> {
        match s.to_ascii_lowercase().as_str() {
            "rk4" => Ok(Method::Rk4),
            "dp5" | "dopri5" | "rk45" => Ok(Method::Dopri5),
            "dop853" => Ok(Method::Dop853),
            "ros4" | "rosenbrock" => Ok(Method::Ros4),
            "rodas5p" => Ok(Method::Rodas5P),
            _ => Err(UnknownMethod { name: s.to_string() }),
        }
    }
}
