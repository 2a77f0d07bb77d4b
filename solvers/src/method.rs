//! The integration methods this crate provides, by name.

use std::fmt;

/// An integration method. The names are those a model file uses (`solver = { method = "rk4" }`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Explicit (forward) Euler, fixed step, order 1.
    Euler,
    /// Classical Runge-Kutta, fixed step, order 4.
    Rk4,
    /// Dormand-Prince 5(4), variable step, with 4th-order dense output.
    Dopri5,
    /// Fixed step; linearly implicit Euler steps combined by Aitken-Neville extrapolation
    /// (Simulink's ode14x), for stiff systems on a fixed grid.
    Ode14x,
    /// Backward (implicit) Euler, fixed step, order 1, L-stable.
    BackwardEuler,
    /// Trapezoidal rule, fixed step, order 2, A-stable.
    Trapezoidal,
    /// Radau IIA of order 5, variable step, stiff ODEs and index-1 DAEs.
    Radau5,
    /// Variable-order (1-5), variable-step BDF/NDF, stiff ODEs and index-1 DAEs.
    Bdf,
}

impl Method {
    /// Every method, in the order a user listing should show them.
    pub const ALL: &'static [Method] = &[
        Method::Euler,
        Method::Rk4,
        Method::Dopri5,
        Method::Ode14x,
        Method::BackwardEuler,
        Method::Trapezoidal,
        Method::Radau5,
        Method::Bdf,
    ];

    /// Parses a method name, ignoring ASCII case. Simulink's names for the same methods
    /// (`ode1`, `ode4`, `ode45`) are accepted too, since that is what a Simulink user will
    /// type first.
    pub fn from_name(s: &str) -> Option<Method> {
        let s = s.trim();
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.name().eq_ignore_ascii_case(s) || m.simulink_name().eq_ignore_ascii_case(s))
    }

    /// The canonical name, as accepted by [`Method::from_name`].
    pub fn name(self) -> &'static str {
        match self {
            Method::Euler => "euler",
            Method::Rk4 => "rk4",
            Method::Dopri5 => "dopri5",
            Method::Ode14x => "ode14x",
            Method::BackwardEuler => "backward_euler",
            Method::Trapezoidal => "trapezoidal",
            Method::Radau5 => "radau5",
            Method::Bdf => "bdf",
        }
    }

    /// Simulink's name for the same method.
    pub fn simulink_name(self) -> &'static str {
        match self {
            Method::Euler => "ode1",
            Method::Rk4 => "ode4",
            Method::Dopri5 => "ode45",
            Method::Ode14x => "ode14x",
            Method::BackwardEuler => "ode1be",
            Method::Trapezoidal => "trapezoidal",
            Method::Radau5 => "radau5",
            Method::Bdf => "ode15s",
        }
    }

    /// True if the method steps on a fixed grid and therefore needs `SolverOptions::step`.
    pub fn is_fixed_step(self) -> bool {
        match self {
            Method::Euler | Method::Rk4 | Method::Ode14x | Method::BackwardEuler | Method::Trapezoidal => true,
            Method::Dopri5 | Method::Radau5 | Method::Bdf => false,
        }
    }

    /// Classical order of convergence of the method's solution.
    pub fn order(self) -> u32 {
        match self {
            Method::Euler => 1,
            Method::Rk4 => 4,
            Method::Dopri5 => 5,
            Method::Ode14x => 4,
            Method::BackwardEuler => 1,
            Method::Trapezoidal => 2,
            Method::Radau5 => 5,
            Method::Bdf => 5,
        }
    }

    /// True if the method solves implicit equations with a Jacobian (and so handles stiff
    /// systems and, where noted, algebraic components).
    pub fn is_implicit(self) -> bool {
        self.explicit_tableau().is_none()
    }

    /// The Butcher tableau of an explicit method; `None` for an implicit one.
    pub fn explicit_tableau(self) -> Option<&'static crate::ExplicitTableau> {
        match self {
            Method::Euler => Some(&crate::euler::TABLEAU),
            Method::Rk4 => Some(&crate::rk4::TABLEAU),
            Method::Dopri5 => Some(&crate::dopri5::TABLEAU),
            Method::Ode14x | Method::BackwardEuler | Method::Trapezoidal | Method::Radau5 | Method::Bdf => None,
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for &m in Method::ALL {
            assert_eq!(Method::from_name(m.name()), Some(m));
            assert_eq!(Method::from_name(m.simulink_name()), Some(m));
            assert_eq!(Method::from_name(&m.name().to_uppercase()), Some(m));
        }
        assert_eq!(Method::from_name("ode45"), Some(Method::Dopri5));
        assert_eq!(Method::from_name("radau"), None);
        assert_eq!(Method::from_name("ode15s"), Some(Method::Bdf));
        assert!(Method::Rk4.is_fixed_step() && Method::Euler.is_fixed_step());
        assert!(!Method::Dopri5.is_fixed_step());
        assert_eq!(Method::Dopri5.to_string(), "dopri5");
    }
}
