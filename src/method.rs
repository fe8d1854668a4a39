//! The integration method a run uses: a plain enum, a leaf of the crate
//! (the schemes themselves are crate-private in `integration::method`).

use thiserror::Error;

/// The integration method of a run (see [`solve`](crate::solve) for an
/// example; [`Method::Ros4`] runs through [`solve_stiff`](crate::solve_stiff)).
///
/// One spelling everywhere: [`Method::name`], [`Display`](std::fmt::Display),
/// serde and [`FromStr`](std::str::FromStr) use the short names `rk4`,
/// `dp5`, `dop853`, `ros4` (parsing is case-insensitive and also takes
/// `dopri5`, `rk45` and `rosenbrock`).
///
/// ```
/// use filippov::{Method, UnknownMethod};
/// assert_eq!("DP5".parse::<Method>(), Ok(Method::Dopri5));
/// assert_eq!(Method::Dopri5.name(), "dp5");
/// let e: UnknownMethod = "euler".parse::<Method>().unwrap_err();
/// assert_eq!(e.name, "euler");
/// assert_eq!(e.to_string(), "unknown method 'euler' (expected rk4, dp5, dop853 or ros4)");
/// assert_eq!(UnknownMethod::accepted(), ["rk4", "dp5", "dop853", "ros4"]);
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
}

impl Method {
    /// Short lower-case name (`rk4`, `dp5`, `dop853`, `ros4`), as serde and
    /// [`Display`](std::fmt::Display) spell it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Method::Rk4 => "rk4",
            Method::Dopri5 => "dp5",
            Method::Dop853 => "dop853",
            Method::Ros4 => "ros4",
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A method name [`Method`]'s `FromStr` does not know.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown method '{name}' (expected rk4, dp5, dop853 or ros4)")]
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
        &["rk4", "dp5", "dop853", "ros4"]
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
            _ => Err(UnknownMethod { name: s.to_string() }),
        }
    }
}
