//! Physical dimensions as exponents of the SI base units.
//!
//! Angles are dimensionless (SI convention), so `rad/s`, `rpm` and `Hz` all have the
//! dimension 1/s and `N*m/rad` is a torque. Values inside blocksim are always SI; units
//! appear only at the edges (model files, CSV headers, the viewer).

use std::fmt;

/// Exponents of metre, kilogram, second, ampere and kelvin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Dim {
    /// Exponent of the metre.
    pub m: i8,
    /// Exponent of the kilogram.
    pub kg: i8,
    /// Exponent of the second.
    pub s: i8,
    /// Exponent of the ampere.
    pub a: i8,
    /// Exponent of the kelvin.
    pub k: i8,
}

const fn dim(m: i8, kg: i8, s: i8, a: i8) -> Dim {
    Dim { m, kg, s, a, k: 0 }
}

impl Dim {
    /// All exponents zero: pure numbers, ratios, angles; also [`Dim::default`].
    pub const DIMENSIONLESS: Dim = dim(0, 0, 0, 0);
    /// Angle, rad: dimensionless by the SI convention.
    pub const ANGLE: Dim = Dim::DIMENSIONLESS;
    /// Time, s.
    pub const TIME: Dim = dim(0, 0, 1, 0);
    /// Frequency, 1/s (Hz); the same dimension as [`Dim::ANGULAR_SPEED`].
    pub const FREQUENCY: Dim = dim(0, 0, -1, 0);
    /// Angular speed, rad/s (= 1/s); `rpm` has this dimension.
    pub const ANGULAR_SPEED: Dim = Dim::FREQUENCY;
    /// Angular acceleration, rad/s^2 (= 1/s^2).
    pub const ANGULAR_ACCELERATION: Dim = dim(0, 0, -2, 0);
    /// Length, m.
    pub const LENGTH: Dim = dim(1, 0, 0, 0);
    /// Area, m^2.
    pub const AREA: Dim = dim(2, 0, 0, 0);
    /// Volume, m^3.
    pub const VOLUME: Dim = dim(3, 0, 0, 0);
    /// Mass, kg.
    pub const MASS: Dim = dim(0, 1, 0, 0);
    /// Moment of inertia, kg*m^2.
    pub const INERTIA: Dim = dim(2, 1, 0, 0);
    /// Translational speed, m/s.
    pub const SPEED: Dim = dim(1, 0, -1, 0);
    /// Translational acceleration, m/s^2.
    pub const ACCELERATION: Dim = dim(1, 0, -2, 0);
    /// Force, N = kg*m/s^2.
    pub const FORCE: Dim = dim(1, 1, -2, 0);
    /// Torque, N*m = kg*m^2/s^2; the same dimension as [`Dim::ENERGY`].
    pub const TORQUE: Dim = dim(2, 1, -2, 0);
    /// Energy, J (= N*m, indistinguishable from [`Dim::TORQUE`]).
    pub const ENERGY: Dim = Dim::TORQUE;
    /// Power, W = kg*m^2/s^3.
    pub const POWER: Dim = dim(2, 1, -3, 0);
    /// Pressure, Pa = N/m^2.
    pub const PRESSURE: Dim = dim(-1, 1, -2, 0);
    /// Translational stiffness, N/m.
    pub const STIFFNESS: Dim = dim(0, 1, -2, 0);
    /// Torsional stiffness, N*m/rad (= N*m since rad is dimensionless).
    pub const TORSIONAL_STIFFNESS: Dim = Dim::TORQUE;
    /// Translational viscous damping, N*s/m.
    pub const DAMPING: Dim = dim(0, 1, -1, 0);
    /// Torsional viscous damping, N*m*s/rad.
    pub const TORSIONAL_DAMPING: Dim = dim(2, 1, -1, 0);
    /// Volume flow, m^3/s.
    pub const FLOW: Dim = dim(3, 0, -1, 0);
    /// Mass density, kg/m^3.
    pub const DENSITY: Dim = dim(-3, 1, 0, 0);
    /// Dynamic viscosity, Pa*s.
    pub const VISCOSITY: Dim = dim(-1, 1, -1, 0);
    /// Kinematic viscosity, m^2/s.
    pub const KINEMATIC_VISCOSITY: Dim = dim(2, 0, -1, 0);
    /// Electric current, A.
    pub const CURRENT: Dim = dim(0, 0, 0, 1);
    /// Voltage, V = kg*m^2/(s^3*A).
    pub const VOLTAGE: Dim = dim(2, 1, -3, -1);
    /// Electrical resistance, Ohm = V/A.
    pub const RESISTANCE: Dim = dim(2, 1, -3, -2);
    /// Inductance, H = V*s/A.
    pub const INDUCTANCE: Dim = dim(2, 1, -2, -2);
    /// Thermodynamic temperature, K.
    pub const TEMPERATURE: Dim = Dim { m: 0, kg: 0, s: 0, a: 0, k: 1 };
    /// Heat capacity, J/K.
    pub const HEAT_CAPACITY: Dim = Dim { m: 2, kg: 1, s: -2, a: 0, k: -1 };
    /// Thermal conductance (heat flow per kelvin), W/K.
    pub const THERMAL_CONDUCTANCE: Dim = Dim { m: 2, kg: 1, s: -3, a: 0, k: -1 };

    /// Whether every exponent is zero (angles included).
    pub fn is_dimensionless(self) -> bool {
        self == Dim::DIMENSIONLESS
    }

    /// `self^n`; `None` if an exponent would leave the i8 range (or the product the
    /// i32 one: `L^812831128`, m^3 to a power that fits an i32, once wrapped to m^2).
    pub fn powi(self, n: i32) -> Option<Dim> {
        let p = |e: i8| i32::from(e).checked_mul(n).and_then(|e| i8::try_from(e).ok());
        Some(Dim { m: p(self.m)?, kg: p(self.kg)?, s: p(self.s)?, a: p(self.a)?, k: p(self.k)? })
    }

    /// `self^(1/n)`, if every exponent is divisible by `n`.
    pub fn root(self, n: i8) -> Option<Dim> {
        let r = |e: i8| if e % n == 0 { Some(e / n) } else { None };
        Some(Dim { m: r(self.m)?, kg: r(self.kg)?, s: r(self.s)?, a: r(self.a)?, k: r(self.k)? })
    }

    /// A familiar name for the dimension, if it has one ("torque", "pressure", ...).
    pub fn name(self) -> Option<&'static str> {
        NAMED.iter().find(|(d, _, _)| *d == self).map(|(_, n, _)| *n)
    }

    /// The SI unit a value of this dimension is written in (`"N*m"`, `"Pa"`, `"rad/s"`).
    pub fn si_unit(self) -> String {
        if let Some((_, _, u)) = NAMED.iter().find(|(d, _, _)| *d == self) {
            return (*u).to_string();
        }
        self.to_string()
    }
}

/// The SI unit a signal is shown with (CSV headers, the viewer, display units): its
/// dimension, and the unit's name where the dimension has more than one reading, since
/// angles are dimensionless and an energy has the dimension of a torque (`rad`, `J`);
/// without a name it is [`Dim::si_unit`]'s. Values stay SI numbers: only the text differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignalUnit {
    /// The dimension.
    pub dim: Dim,
    /// The unit's name, if not [`Dim::si_unit`]'s.
    pub name: Option<&'static str>,
}

impl SignalUnit {
    /// An angle, in rad.
    pub const RADIAN: SignalUnit = SignalUnit { dim: Dim::ANGLE, name: Some("rad") };
    /// An energy, in J.
    pub const JOULE: SignalUnit = SignalUnit { dim: Dim::ENERGY, name: Some("J") };
    /// A pure number (a ratio, a count, a mode), unit 1.
    pub const NUMBER: SignalUnit = SignalUnit { dim: Dim::DIMENSIONLESS, name: None };

    /// The unit of dimension `dim`, named by [`Dim::si_unit`].
    pub const fn of(dim: Dim) -> Self {
        SignalUnit { dim, name: None }
    }

    /// Its text: `rad`, `J`, `N*m`, `1`.
    pub fn text(self) -> String {
        self.name.map_or_else(|| self.dim.si_unit(), str::to_string)
    }

    /// What it measures: `angle`, `energy`, or its dimension's name ([`Dim::name`]).
    pub fn quantity(self) -> Option<&'static str> {
        match self.name {
            Some("rad") => Some("angle"),
            Some("J") => Some("energy"),
            _ => self.dim.name(),
        }
    }

    /// Whether it is a pure number with no other reading (not an angle).
    fn is_number(self) -> bool {
        self == SignalUnit::NUMBER
    }

    /// The unit of a product: a pure number keeps the other's name (twice an energy is an
    /// energy), power times time is an energy and angular speed times time an angle (an
    /// integrator's output); other names do not carry over. `None` if an exponent would
    /// leave -127..=127 (`m^100` times `m^100`): that unit is not known, not wrapped.
    pub fn times(self, other: SignalUnit) -> Option<SignalUnit> {
        let dim = crate::units::checked_mul(self.dim, other.dim, false)?;
        let name = if self.is_number() {
            other.name
        } else if other.is_number() {
            self.name
        } else {
            let pair = |a: SignalUnit, b: SignalUnit| match (a.dim, b.dim) {
                (Dim::POWER, Dim::TIME) => Some("J"),
                (Dim::ANGULAR_SPEED, Dim::TIME) if a.name.is_none() => Some("rad"),
                _ => None,
            };
            pair(self, other).or_else(|| pair(other, self))
        };
        Some(SignalUnit { dim, name })
    }

    /// The unit of a quotient: divided by a pure number it keeps its name. `None` if an
    /// exponent would leave -127..=127.
    pub fn per(self, other: SignalUnit) -> Option<SignalUnit> {
        let name = if other.is_number() { self.name } else { None };
        Some(SignalUnit { dim: crate::units::checked_mul(self.dim, other.dim, true)?, name })
    }
}

/// Dimensions with a name and the SI unit shown for them; the first match wins, so the
/// more common reading of an ambiguous dimension comes first (torque before energy).
const NAMED: &[(Dim, &str, &str)] = &[
    (Dim::DIMENSIONLESS, "dimensionless", "1"),
    (Dim::TIME, "time", "s"),
    (Dim::ANGULAR_SPEED, "angular speed", "rad/s"),
    (Dim::ANGULAR_ACCELERATION, "angular acceleration", "rad/s^2"),
    (Dim::LENGTH, "length", "m"),
    (Dim::AREA, "area", "m^2"),
    (Dim::VOLUME, "volume", "m^3"),
    (Dim::MASS, "mass", "kg"),
    (Dim::INERTIA, "inertia", "kg*m^2"),
    (Dim::SPEED, "speed", "m/s"),
    (Dim::ACCELERATION, "acceleration", "m/s^2"),
    (Dim::FORCE, "force", "N"),
    (Dim::TORQUE, "torque", "N*m"),
    (Dim::POWER, "power", "W"),
    (Dim::PRESSURE, "pressure", "Pa"),
    (Dim::STIFFNESS, "stiffness", "N/m"),
    (Dim::DAMPING, "damping", "N*s/m"),
    (Dim::TORSIONAL_DAMPING, "torsional damping", "N*m*s/rad"),
    (Dim::FLOW, "flow", "m^3/s"),
    (Dim::DENSITY, "density", "kg/m^3"),
    (Dim::VISCOSITY, "viscosity", "Pa*s"),
    (Dim::KINEMATIC_VISCOSITY, "kinematic viscosity", "m^2/s"),
    (Dim::CURRENT, "current", "A"),
    (Dim::VOLTAGE, "voltage", "V"),
    (Dim::RESISTANCE, "resistance", "Ohm"),
    (Dim::INDUCTANCE, "inductance", "H"),
    (Dim::TEMPERATURE, "temperature", "K"),
    (Dim::HEAT_CAPACITY, "heat capacity", "J/K"),
    (Dim::THERMAL_CONDUCTANCE, "thermal conductance", "W/K"),
];

impl std::ops::Mul for Dim {
    type Output = Dim;
    fn mul(self, o: Dim) -> Dim {
        Dim { m: self.m + o.m, kg: self.kg + o.kg, s: self.s + o.s, a: self.a + o.a, k: self.k + o.k }
    }
}

impl std::ops::Div for Dim {
    type Output = Dim;
    fn div(self, o: Dim) -> Dim {
        Dim { m: self.m - o.m, kg: self.kg - o.kg, s: self.s - o.s, a: self.a - o.a, k: self.k - o.k }
    }
}

impl fmt::Display for Dim {
    /// Base-unit form, e.g. `kg*m^2/s^2`; `1` when dimensionless.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts = [("kg", self.kg), ("m", self.m), ("s", self.s), ("A", self.a), ("K", self.k)];
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (name, e) in parts {
            let term = |e: i8| if e == 1 { name.to_string() } else { format!("{name}^{e}") };
            match e.cmp(&0) {
                std::cmp::Ordering::Greater => num.push(term(e)),
                std::cmp::Ordering::Less => den.push(term(-e)),
                std::cmp::Ordering::Equal => {}
            }
        }
        let num = if num.is_empty() { "1".to_string() } else { num.join("*") };
        if den.is_empty() {
            write!(f, "{num}")
        } else {
            write!(f, "{num}/{}", den.join("/"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algebra() {
        assert_eq!(Dim::FORCE * Dim::LENGTH, Dim::TORQUE);
        assert_eq!(Dim::TORQUE / Dim::INERTIA, Dim::ANGULAR_ACCELERATION);
        assert_eq!(Dim::AREA.root(2), Some(Dim::LENGTH));
        assert_eq!(Dim::LENGTH.root(2), None);
        assert_eq!(Dim::LENGTH.powi(3), Some(Dim::VOLUME));
        // fuzz/regressions/expr/unit_exponent_overflow.txt: 3 * 812831128 > i32::MAX.
        assert_eq!(Dim::VOLUME.powi(812_831_128), None);
        assert_eq!(Dim::VOLUME.powi(1_431_655_766), None, "3 * n wraps to 2 in an i32");
        assert_eq!(Dim::LENGTH.powi(i32::MIN), None);
        assert_eq!(Dim::DIMENSIONLESS.powi(i32::MAX), Some(Dim::DIMENSIONLESS));
        assert_eq!(Dim::PRESSURE * Dim::AREA, Dim::FORCE);
        assert_eq!(Dim::VOLTAGE / Dim::CURRENT, Dim::RESISTANCE);
    }

    #[test]
    fn display() {
        assert_eq!(Dim::TORQUE.to_string(), "kg*m^2/s^2");
        assert_eq!(Dim::DIMENSIONLESS.to_string(), "1");
        assert_eq!(Dim::TORQUE.si_unit(), "N*m");
        assert_eq!(Dim::FREQUENCY.name(), Some("angular speed"));
    }

    #[test]
    fn signal_units_name_what_their_dimension_leaves_open() {
        let s = SignalUnit::of(Dim::TIME);
        assert_eq!(SignalUnit::of(Dim::POWER).times(s), Some(SignalUnit::JOULE), "a time integral of power");
        assert_eq!(s.times(SignalUnit::of(Dim::POWER)).unwrap().text(), "J");
        assert_eq!(SignalUnit::of(Dim::ANGULAR_SPEED).times(s), Some(SignalUnit::RADIAN), "a time integral of speed");
        assert_eq!(SignalUnit::JOULE.times(SignalUnit::NUMBER), Some(SignalUnit::JOULE), "twice an energy");
        assert_eq!(SignalUnit::JOULE.per(s).unwrap().text(), "W");
        assert_eq!(SignalUnit::RADIAN.per(s).unwrap().text(), "rad/s");
        assert_eq!(SignalUnit::RADIAN.times(s).unwrap().name, None, "rad*s has no name of its own");
        assert_eq!(SignalUnit::of(Dim::FORCE).times(SignalUnit::of(Dim::LENGTH)).unwrap().text(), "N*m");
        // A product or quotient whose exponent would leave the i8 range is not known (it
        // overflowed: a panic with overflow checks, `1/m^56` in a CSV header without).
        let big = SignalUnit::of(Dim::LENGTH.powi(100).unwrap());
        assert_eq!(big.times(big), None);
        assert_eq!(big.per(SignalUnit::of(Dim::LENGTH.powi(-100).unwrap())), None);
        assert_eq!(big.per(big), Some(SignalUnit::NUMBER));
        assert_eq!(SignalUnit::NUMBER.text(), "1");
    }
}
