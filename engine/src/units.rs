//! Units of measurement at the edges of a model: `"800 rpm"`, `"17000 bar"`, `"kg*m^2"`.
//!
//! Inside blocksim every value is SI; a unit is only a scale to SI and a [`Dim`].
//!
//! # Unit expressions
//!
//! ```text
//! unit   := factor (sep factor)*
//! sep    := '*' | '·' | '/' | whitespace         (whitespace is a product: `kg m^2`)
//! factor := (name | '1' | '(' unit ')') ['^' ['-' | '+'] digits]
//! ```
//!
//! Operators apply left to right, so `a/b/c` is `a/(b*c)` and `a/b*c` is `(a/b)*c`; `^`
//! binds to the one factor before it (`s^-1`, `mm^2`, `(rad/s)^2`). Names are an
//! explicit, case-sensitive table rather than SI prefixes applied generically: prefixing
//! is ambiguous for the names engineers actually write (`min`, `mm`, `mph`, `Nm`, `t`),
//! and a table makes every accepted spelling visible in one place.
//!
//! Angles are dimensionless, so `rad`, `deg` and `rev` only scale (`rpm` is `rev/min`,
//! 2*pi/60 rad/s). `Hz` is SI's 1/s: a frequency, *not* revolutions per second (write
//! `rev/s` for that). Temperatures are absolute (`K`): an offset scale such as degrees
//! Celsius can't be a factor, so it is refused with a hint.

use std::f64::consts::PI;

use crate::dim::Dim;
use crate::error::{nearest, ModelErrorKind};
use crate::expr::ExprError;
use crate::quantity::Quantity;

const fn d(m: i8, kg: i8, s: i8, a: i8) -> Dim {
    Dim { m, kg, s, a, k: 0 }
}

const CAPACITANCE: Dim = d(-2, -1, 4, 2);
const MAGNETIC_FLUX: Dim = d(2, 1, -2, -1);
const FLUX_DENSITY: Dim = d(0, 1, -2, -1);

/// Every unit name blocksim accepts: name, scale to SI, dimension.
const UNITS: &[(&str, f64, Dim)] = &[
    // time
    ("s", 1.0, Dim::TIME),
    ("ms", 1e-3, Dim::TIME),
    ("us", 1e-6, Dim::TIME),
    ("µs", 1e-6, Dim::TIME),
    ("μs", 1e-6, Dim::TIME),
    ("ns", 1e-9, Dim::TIME),
    ("min", 60.0, Dim::TIME),
    ("h", 3600.0, Dim::TIME),
    // length
    ("m", 1.0, Dim::LENGTH),
    ("mm", 1e-3, Dim::LENGTH),
    ("cm", 1e-2, Dim::LENGTH),
    ("km", 1e3, Dim::LENGTH),
    ("um", 1e-6, Dim::LENGTH),
    ("µm", 1e-6, Dim::LENGTH),
    ("μm", 1e-6, Dim::LENGTH),
    ("in", 0.0254, Dim::LENGTH),
    ("ft", 0.3048, Dim::LENGTH),
    ("mi", 1609.344, Dim::LENGTH),
    // volume
    ("L", 1e-3, Dim::VOLUME),
    ("l", 1e-3, Dim::VOLUME),
    ("mL", 1e-6, Dim::VOLUME),
    ("ml", 1e-6, Dim::VOLUME),
    ("cc", 1e-6, Dim::VOLUME),
    // mass
    ("kg", 1.0, Dim::MASS),
    ("g", 1e-3, Dim::MASS),
    ("mg", 1e-6, Dim::MASS),
    ("t", 1e3, Dim::MASS),
    ("lb", 0.453_592_37, Dim::MASS),
    // angle
    ("rad", 1.0, Dim::ANGLE),
    ("mrad", 1e-3, Dim::ANGLE),
    ("deg", PI / 180.0, Dim::ANGLE),
    ("°", PI / 180.0, Dim::ANGLE),
    ("rev", 2.0 * PI, Dim::ANGLE),
    // angular speed and frequency
    ("rpm", 2.0 * PI / 60.0, Dim::ANGULAR_SPEED),
    ("Hz", 1.0, Dim::FREQUENCY),
    ("kHz", 1e3, Dim::FREQUENCY),
    // speed
    ("kph", 1.0 / 3.6, Dim::SPEED),
    ("mph", 0.447_04, Dim::SPEED),
    // force
    ("N", 1.0, Dim::FORCE),
    ("mN", 1e-3, Dim::FORCE),
    ("kN", 1e3, Dim::FORCE),
    ("MN", 1e6, Dim::FORCE),
    ("lbf", 4.448_221_615_260_5, Dim::FORCE),
    // torque
    ("Nm", 1.0, Dim::TORQUE),
    ("Nmm", 1e-3, Dim::TORQUE),
    ("kNm", 1e3, Dim::TORQUE),
    // pressure
    ("Pa", 1.0, Dim::PRESSURE),
    ("hPa", 1e2, Dim::PRESSURE),
    ("kPa", 1e3, Dim::PRESSURE),
    ("MPa", 1e6, Dim::PRESSURE),
    ("GPa", 1e9, Dim::PRESSURE),
    ("bar", 1e5, Dim::PRESSURE),
    ("mbar", 1e2, Dim::PRESSURE),
    ("psi", 6_894.757_293_168_361, Dim::PRESSURE),
    ("atm", 101_325.0, Dim::PRESSURE),
    // energy
    ("J", 1.0, Dim::ENERGY),
    ("kJ", 1e3, Dim::ENERGY),
    ("MJ", 1e6, Dim::ENERGY),
    ("Wh", 3600.0, Dim::ENERGY),
    ("kWh", 3.6e6, Dim::ENERGY),
    // power
    ("W", 1.0, Dim::POWER),
    ("mW", 1e-3, Dim::POWER),
    ("kW", 1e3, Dim::POWER),
    ("MW", 1e6, Dim::POWER),
    // mechanical horsepower (550 ft*lbf/s) and metric horsepower (Pferdestärke)
    ("hp", 745.699_871_582_270_2, Dim::POWER),
    ("PS", 735.498_75, Dim::POWER),
    // flow
    ("lpm", 1e-3 / 60.0, Dim::FLOW),
    // viscosity
    ("cP", 1e-3, Dim::VISCOSITY),
    ("cSt", 1e-6, Dim::KINEMATIC_VISCOSITY),
    // electrical
    ("A", 1.0, Dim::CURRENT),
    ("mA", 1e-3, Dim::CURRENT),
    ("kA", 1e3, Dim::CURRENT),
    ("V", 1.0, Dim::VOLTAGE),
    ("mV", 1e-3, Dim::VOLTAGE),
    ("kV", 1e3, Dim::VOLTAGE),
    ("Ohm", 1.0, Dim::RESISTANCE),
    ("ohm", 1.0, Dim::RESISTANCE),
    ("Ω", 1.0, Dim::RESISTANCE),
    ("mOhm", 1e-3, Dim::RESISTANCE),
    ("mΩ", 1e-3, Dim::RESISTANCE),
    ("kOhm", 1e3, Dim::RESISTANCE),
    ("kΩ", 1e3, Dim::RESISTANCE),
    ("MOhm", 1e6, Dim::RESISTANCE),
    ("MΩ", 1e6, Dim::RESISTANCE),
    ("H", 1.0, Dim::INDUCTANCE),
    ("mH", 1e-3, Dim::INDUCTANCE),
    ("uH", 1e-6, Dim::INDUCTANCE),
    ("µH", 1e-6, Dim::INDUCTANCE),
    ("F", 1.0, CAPACITANCE),
    ("mF", 1e-3, CAPACITANCE),
    ("uF", 1e-6, CAPACITANCE),
    ("µF", 1e-6, CAPACITANCE),
    ("nF", 1e-9, CAPACITANCE),
    ("Wb", 1.0, MAGNETIC_FLUX),
    ("T", 1.0, FLUX_DENSITY),
    // temperature
    ("K", 1.0, Dim::TEMPERATURE),
    // dimensionless
    ("%", 0.01, Dim::DIMENSIONLESS),
];

/// `a*b` (or `a/b` when `divide`), `None` if an exponent would leave -127..=127:
/// `Dim::mul` would overflow on `m^100*m^100`, and user text must not make it panic.
pub(crate) fn checked_mul(a: Dim, b: Dim, divide: bool) -> Option<Dim> {
    let f = |x: i8, y: i8| if divide { x.checked_sub(y) } else { x.checked_add(y) };
    symmetric(Dim { m: f(a.m, b.m)?, kg: f(a.kg, b.kg)?, s: f(a.s, b.s)?, a: f(a.a, b.a)?, k: f(a.k, b.k)? })
}

/// `d` if every exponent is in -127..=127, the range every dimension read from model
/// text stays in: -128 is an i8 too, but it has no negation, and a dimension is negated
/// to divide by it and to display it (`1/m^128`).
pub(crate) fn symmetric(d: Dim) -> Option<Dim> {
    (![d.m, d.kg, d.s, d.a, d.k].contains(&i8::MIN)).then_some(d)
}

fn lookup(name: &str) -> Option<(f64, Dim)> {
    UNITS.iter().find(|(n, _, _)| *n == name).map(|&(_, s, d)| (s, d))
}

/// Whether `name` is a unit blocksim knows (`"rpm"`, `"N"`, `"%"`); products such as
/// `"N*m"` are unit expressions, not names.
pub fn is_unit_name(name: &str) -> bool {
    lookup(name).is_some()
}

/// All unit names, for suggestions and documentation.
pub fn unit_names() -> impl Iterator<Item = &'static str> + Clone {
    UNITS.iter().map(|(n, _, _)| *n)
}

pub(crate) fn is_name_start(c: char) -> bool {
    c.is_ascii_alphabetic() || matches!(c, '_' | '%' | 'Ω' | 'µ' | 'μ' | '°')
}

fn is_name_char(c: char) -> bool {
    is_name_start(c) || c.is_ascii_digit()
}

fn bad_unit(offset: usize, len: usize, message: impl Into<String>, help: Option<String>) -> ExprError {
    ExprError { kind: ModelErrorKind::BadUnit, offset, len, message: message.into(), help }
}

/// The help for an unknown unit name: a case slip, a missing `^`, an offset temperature
/// scale, or the nearest name.
fn unknown_unit_help(name: &str) -> Option<String> {
    if let Some(n) = unit_names().find(|n| n.eq_ignore_ascii_case(name)) {
        return Some(format!("did you mean `{n}`? (unit names are case-sensitive)"));
    }
    let digits = name.trim_start_matches(|c: char| !c.is_ascii_digit());
    if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) {
        let base = &name[..name.len() - digits.len()];
        if is_unit_name(base) {
            return Some(format!("did you mean `{base}^{digits}`?"));
        }
    }
    if matches!(name, "C" | "degC" | "°C" | "degF" | "°F") {
        return Some("temperatures are absolute, in kelvin: write e.g. `293.15 K`".into());
    }
    nearest(name, unit_names()).map(|n| format!("did you mean `{n}`?"))
}

fn unknown_unit(name: &str, offset: usize) -> ExprError {
    bad_unit(offset, name.len(), format!("unknown unit `{name}`"), unknown_unit_help(name))
}

/// Scale to SI and dimension of a unit expression: `"rpm"` -> (2*pi/60, 1/s),
/// `"N*m/rad"` -> (1, torque). Error offsets are byte offsets into `text`.
pub fn parse_unit(text: &str) -> Result<(f64, Dim), ExprError> {
    let mut p = UnitParser { text, pos: 0 };
    p.skip_ws();
    if p.pos == text.len() {
        return Err(bad_unit(0, text.len(), "expected a unit", None));
    }
    let r = p.product()?;
    p.skip_ws();
    match p.peek() {
        None => Ok(r),
        Some(')') => Err(bad_unit(p.pos, 1, "unmatched `)` in unit", None)),
        Some(c) => Err(p.unexpected(c)),
    }
}

struct UnitParser<'a> {
    text: &'a str,
    pos: usize,
}

impl UnitParser<'_> {
    fn peek(&self) -> Option<char> {
        self.text[self.pos..].chars().next()
    }

    fn skip_ws(&mut self) -> bool {
        let start = self.pos;
        while let Some(c) = self.peek().filter(|c| c.is_whitespace()) {
            self.pos += c.len_utf8();
        }
        self.pos > start
    }

    fn unexpected(&self, c: char) -> ExprError {
        let help = match c {
            '.' | '-' => Some("write `*` between units, e.g. `N*m`".to_string()),
            _ => None,
        };
        bad_unit(self.pos, c.len_utf8(), format!("unexpected `{c}` in unit"), help)
    }

    fn too_large(&self, start: usize) -> ExprError {
        bad_unit(start, self.pos - start, "unit exponent is too large", None)
    }

    fn product(&mut self) -> Result<(f64, Dim), ExprError> {
        let (mut scale, mut dim) = self.factor()?;
        loop {
            let save = self.pos;
            let spaced = self.skip_ws();
            let divide = match self.peek() {
                Some('*' | '·') => false,
                Some('/') => true,
                Some(c) if spaced && (is_name_start(c) || c == '(' || c == '1') => {
                    let factor_start = self.pos;
                    let (s, d) = self.factor()?;
                    scale *= s;
                    dim = checked_mul(dim, d, false).ok_or_else(|| self.too_large(factor_start))?;
                    continue;
                }
                _ => {
                    self.pos = save;
                    return Ok((scale, dim));
                }
            };
            let op_pos = self.pos;
            self.pos += self.peek().map_or(1, char::len_utf8);
            self.skip_ws();
            if self.peek().is_none() {
                let op = &self.text[op_pos..op_pos + self.text[op_pos..].chars().next().map_or(1, char::len_utf8)];
                return Err(bad_unit(op_pos, op.len(), format!("expected a unit after `{op}`"), None));
            }
            let factor_start = self.pos;
            let (s, d) = self.factor()?;
            scale = if divide { scale / s } else { scale * s };
            dim = checked_mul(dim, d, divide).ok_or_else(|| self.too_large(factor_start))?;
        }
    }

    fn factor(&mut self) -> Result<(f64, Dim), ExprError> {
        let start = self.pos;
        let (scale, dim) = match self.peek() {
            Some('(') => {
                self.pos += 1;
                self.skip_ws();
                let r = self.product()?;
                self.skip_ws();
                if self.peek() != Some(')') {
                    return Err(bad_unit(start, 1, "unclosed `(` in unit", Some("add `)`".into())));
                }
                self.pos += 1;
                r
            }
            Some('1') if !self.text[self.pos + 1..].starts_with(|c: char| c.is_ascii_digit() || c == '.') => {
                self.pos += 1;
                (1.0, Dim::DIMENSIONLESS)
            }
            Some(c) if is_name_start(c) => {
                let len = self.text[start..].find(|c: char| !is_name_char(c)).unwrap_or(self.text.len() - start);
                let name = &self.text[start..start + len];
                self.pos += len;
                lookup(name).ok_or_else(|| unknown_unit(name, start))?
            }
            Some(c) => return Err(self.unexpected(c)),
            None => return Err(bad_unit(start, 0, "expected a unit", None)),
        };
        if self.peek() != Some('^') {
            return Ok((scale, dim));
        }
        let caret = self.pos;
        self.pos += 1;
        let num_start = self.pos;
        if matches!(self.peek(), Some('-' | '+')) {
            self.pos += 1;
        }
        let digits = self.text[self.pos..].find(|c: char| !c.is_ascii_digit()).unwrap_or(self.text.len() - self.pos);
        self.pos += digits;
        if digits == 0 {
            return Err(bad_unit(
                caret,
                1,
                "expected an integer exponent after `^`",
                Some("e.g. `m^2` or `s^-1`".into()),
            ));
        }
        let exp_text = &self.text[num_start..self.pos];
        let too_large = || bad_unit(start, self.pos - start, "unit exponent is too large", None);
        let e: i32 = exp_text.parse().map_err(|_| too_large())?;
        let dim = dim.powi(e).and_then(symmetric).ok_or_else(too_large)?;
        Ok((scale.powi(e), dim))
    }
}

/// The length in bytes of the unit written right after a number inside an expression
/// (`text` starts at the unit's first character). Inside an expression a unit is one
/// word without spaces, and after `*` or `/` it continues only with a known unit name,
/// so `2 mm*x` is `(2 mm)*x` and `800 rpm + w` is `(800 rpm) + w`.
pub(crate) fn unit_word_len(text: &str) -> usize {
    let name_len = |s: &str| s.find(|c: char| !is_name_char(c)).unwrap_or(s.len());
    let mut pos = 0;
    loop {
        pos += name_len(&text[pos..]);
        let rest = &text[pos..];
        if let Some(exp) = rest.strip_prefix('^') {
            let signed = exp.strip_prefix(['-', '+']).unwrap_or(exp);
            let digits = signed.find(|c: char| !c.is_ascii_digit()).unwrap_or(signed.len());
            if digits > 0 {
                pos += 1 + (exp.len() - signed.len()) + digits;
            }
        }
        let rest = &text[pos..];
        let Some(next) = rest.strip_prefix(['*', '/']) else { return pos };
        let n = name_len(next);
        if n == 0 || !next.starts_with(is_name_start) || !is_unit_name(&next[..n]) {
            return pos;
        }
        pos += 1;
    }
}

/// The byte length of the number at the start of `text` (`12`, `.5`, `1e-3`, `2.`),
/// without a sign; 0 if there is none. An `e` not followed by digits is not an exponent,
/// so `2em` is the number 2 and the word `em`.
pub(crate) fn number_len(text: &str) -> usize {
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
    }
    let int_digits = i;
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
    }
    if i == 0 || (int_digits == 0 && i == 1) {
        return 0;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
            j += 1;
        }
        if j < b.len() && b[j].is_ascii_digit() {
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            i = j;
        }
    }
    i
}

/// A quantity written as a number and an optional unit: `"800 rpm"`, `"-5e-3 m^3/s"`,
/// `"63.9572 mm"`. A bare number (`"12"`) is [`Quantity::plain`]: SI in whatever
/// dimension the parameter declares. Error offsets are byte offsets into `text`.
pub fn parse_quantity(text: &str) -> Result<Quantity, ExprError> {
    let start = text.len() - text.trim_start().len();
    let body = &text[start..];
    let sign_len = usize::from(body.starts_with(['-', '+']));
    let n = number_len(&body[sign_len..]);
    if n == 0 {
        let len = body.chars().next().map_or(0, char::len_utf8);
        return Err(ExprError {
            kind: ModelErrorKind::BadValue,
            offset: start,
            len,
            message: "expected a number".into(),
            help: Some("write a quantity as a number and a unit, e.g. \"800 rpm\"".into()),
        });
    }
    let num_end = start + sign_len + n;
    let number: f64 = text[start..num_end].parse().map_err(|_| ExprError {
        kind: ModelErrorKind::BadValue,
        offset: start,
        len: num_end - start,
        message: "not a number".into(),
        help: None,
    })?;
    if !number.is_finite() {
        return Err(ExprError {
            kind: ModelErrorKind::BadValue,
            offset: start,
            len: num_end - start,
            message: "number is too large".into(),
            help: None,
        });
    }
    let rest = &text[num_end..];
    if rest.trim().is_empty() {
        return Ok(Quantity::plain(number));
    }
    let (scale, dim) = parse_unit(rest).map_err(|mut e| {
        e.offset += num_end;
        e
    })?;
    Ok(Quantity::new(number * scale, dim))
}

#[cfg(test)]
#[path = "units_proptests.rs"]
mod proptests;

#[cfg(test)]
mod tests {
    use super::*;

    fn q(text: &str) -> Quantity {
        parse_quantity(text).unwrap_or_else(|e| panic!("{text}: {e:?}"))
    }

    #[track_caller]
    fn check(text: &str, si: f64, dim: Dim) {
        let got = q(text);
        assert_eq!(got.dim, Some(dim), "{text}");
        let tol = 1e-12 * si.abs().max(f64::MIN_POSITIVE);
        assert!((got.value - si).abs() <= tol, "{text}: {} != {si}", got.value);
    }

    #[track_caller]
    fn check_approx(text: &str, si: f64, rel: f64, dim: Dim) {
        let got = q(text);
        assert_eq!(got.dim, Some(dim), "{text}");
        assert!((got.value - si).abs() <= rel * si.abs(), "{text}: {} != {si}", got.value);
    }

    #[test]
    fn time_and_length() {
        check("1 s", 1.0, Dim::TIME);
        check("0.1 ms", 1e-4, Dim::TIME);
        check("5 us", 5e-6, Dim::TIME);
        check("5 µs", 5e-6, Dim::TIME);
        check("3 ns", 3e-9, Dim::TIME);
        check("2 min", 120.0, Dim::TIME);
        check("1.5 h", 5400.0, Dim::TIME);
        check("1 m", 1.0, Dim::LENGTH);
        check("63.9572 mm", 0.063_957_2, Dim::LENGTH);
        check("4 cm", 0.04, Dim::LENGTH);
        check("2 km", 2000.0, Dim::LENGTH);
        check("7 um", 7e-6, Dim::LENGTH);
        check("1 in", 0.0254, Dim::LENGTH);
        check("1 ft", 0.3048, Dim::LENGTH);
        check("1 mi", 1609.344, Dim::LENGTH);
    }

    #[test]
    fn area_volume_mass() {
        check("3 mm^2", 3e-6, Dim::AREA);
        check("2 cm^2", 2e-4, Dim::AREA);
        check("1 m^3", 1.0, Dim::VOLUME);
        check("1 L", 1e-3, Dim::VOLUME);
        check("1 l", 1e-3, Dim::VOLUME);
        check("250 ml", 2.5e-4, Dim::VOLUME);
        check("250 mL", 2.5e-4, Dim::VOLUME);
        check("50 cc", 5e-5, Dim::VOLUME);
        check("2 kg", 2.0, Dim::MASS);
        check("500 g", 0.5, Dim::MASS);
        check("3 mg", 3e-6, Dim::MASS);
        check("1.2 t", 1200.0, Dim::MASS);
        check("1 lb", 0.453_592_37, Dim::MASS);
    }

    #[test]
    fn angles_and_speeds() {
        check("1 rad", 1.0, Dim::ANGLE);
        check("180 deg", PI, Dim::ANGLE);
        check("90 °", PI / 2.0, Dim::ANGLE);
        check("1 rev", 2.0 * PI, Dim::ANGLE);
        check("5 mrad", 5e-3, Dim::ANGLE);
        check_approx("800 rpm", 83.7758, 1e-6, Dim::ANGULAR_SPEED);
        check("200 rad/s", 200.0, Dim::ANGULAR_SPEED);
        check("1 rev/s", 2.0 * PI, Dim::ANGULAR_SPEED);
        check("50 Hz", 50.0, Dim::FREQUENCY);
        check("2 kHz", 2000.0, Dim::FREQUENCY);
        check("1 km/h", 1.0 / 3.6, Dim::SPEED);
        check("36 kph", 10.0, Dim::SPEED);
        check("1 mph", 0.447_04, Dim::SPEED);
        check("3 m/s", 3.0, Dim::SPEED);
        check("9.81 m/s^2", 9.81, Dim::ACCELERATION);
        check("10 rad/s^2", 10.0, Dim::ANGULAR_ACCELERATION);
    }

    #[test]
    fn mechanics() {
        check("1 N", 1.0, Dim::FORCE);
        check("2 kN", 2000.0, Dim::FORCE);
        check("3 mN", 3e-3, Dim::FORCE);
        check_approx("1 lbf", 4.448_222, 1e-6, Dim::FORCE);
        check("4000 N/s", 4000.0, d(1, 1, -3, 0));
        check("8451 N*m", 8451.0, Dim::TORQUE);
        check("8451 Nm", 8451.0, Dim::TORQUE);
        check("3 kNm", 3000.0, Dim::TORQUE);
        check("3 Nmm", 3e-3, Dim::TORQUE);
        check("1 kg*m^2", 1.0, Dim::INERTIA);
        check("0.2 kg m^2", 0.2, Dim::INERTIA);
        check("1e5 N/m", 1e5, Dim::STIFFNESS);
        check("500 N*m/rad", 500.0, Dim::TORSIONAL_STIFFNESS);
        check("2 N*s/m", 2.0, Dim::DAMPING);
        check("0.01 N*m*s/rad", 0.01, Dim::TORSIONAL_DAMPING);
        check("0.01 N*m/(rad/s)", 0.01, Dim::TORSIONAL_DAMPING);
        check("1 J", 1.0, Dim::ENERGY);
        check("2 kJ", 2000.0, Dim::ENERGY);
        check("1 MJ", 1e6, Dim::ENERGY);
        check("1 Wh", 3600.0, Dim::ENERGY);
        check("1 kWh", 3.6e6, Dim::ENERGY);
        check("1 W", 1.0, Dim::POWER);
        check("90 kW", 9e4, Dim::POWER);
        check("2 MW", 2e6, Dim::POWER);
        check("5 mW", 5e-3, Dim::POWER);
        check_approx("1 hp", 745.6999, 1e-7, Dim::POWER);
        check_approx("1 PS", 735.49875, 1e-9, Dim::POWER);
    }

    #[test]
    fn fluids() {
        check("1 Pa", 1.0, Dim::PRESSURE);
        check("1 hPa", 100.0, Dim::PRESSURE);
        check("3 kPa", 3e3, Dim::PRESSURE);
        check("2 MPa", 2e6, Dim::PRESSURE);
        check("210 GPa", 2.1e11, Dim::PRESSURE);
        check("1 bar", 1e5, Dim::PRESSURE);
        check("17000 bar", 1.7e9, Dim::PRESSURE);
        check("20 mbar", 2000.0, Dim::PRESSURE);
        check_approx("1 psi", 6894.757, 1e-7, Dim::PRESSURE);
        check("1 atm", 101_325.0, Dim::PRESSURE);
        check("-5e-3 m^3/s", -5e-3, Dim::FLOW);
        check_approx("1 L/min", 1.6667e-5, 1e-4, Dim::FLOW);
        check("1 L/min", 1e-3 / 60.0, Dim::FLOW);
        check("6 lpm", 1e-4, Dim::FLOW);
        check("850 kg/m^3", 850.0, Dim::DENSITY);
        check("0.03 Pa*s", 0.03, Dim::VISCOSITY);
        check("30 cP", 0.03, Dim::VISCOSITY);
        check("46 cSt", 4.6e-5, Dim::KINEMATIC_VISCOSITY);
        check("46 mm^2/s", 4.6e-5, Dim::KINEMATIC_VISCOSITY);
    }

    #[test]
    fn electrical_and_other() {
        check("2 A", 2.0, Dim::CURRENT);
        check("20 mA", 0.02, Dim::CURRENT);
        check("1 kA", 1000.0, Dim::CURRENT);
        check("12 V", 12.0, Dim::VOLTAGE);
        check("5 mV", 5e-3, Dim::VOLTAGE);
        check("1 kV", 1e3, Dim::VOLTAGE);
        check("2 Ohm", 2.0, Dim::RESISTANCE);
        check("2 ohm", 2.0, Dim::RESISTANCE);
        check("2 Ω", 2.0, Dim::RESISTANCE);
        check("5 mOhm", 5e-3, Dim::RESISTANCE);
        check("5 kΩ", 5e3, Dim::RESISTANCE);
        check("1 V/A", 1.0, Dim::RESISTANCE);
        check("3 H", 3.0, Dim::INDUCTANCE);
        check("3 mH", 3e-3, Dim::INDUCTANCE);
        check("3 uH", 3e-6, Dim::INDUCTANCE);
        check("10 uF", 1e-5, CAPACITANCE);
        check("1 F", 1.0, Dim::VOLTAGE.powi(-1).unwrap() * Dim::CURRENT * Dim::TIME);
        check("0.05 Wb", 0.05, Dim::VOLTAGE * Dim::TIME);
        check("1 T", 1.0, MAGNETIC_FLUX / Dim::AREA);
        check("0.05 N*m/A", 0.05, MAGNETIC_FLUX);
        check("0.05 V*s/rad", 0.05, MAGNETIC_FLUX);
        check("293.15 K", 293.15, Dim::TEMPERATURE);
        check("12 %", 0.12, Dim::DIMENSIONLESS);
        check("12%", 0.12, Dim::DIMENSIONLESS);
    }

    #[test]
    fn unit_expressions() {
        assert_eq!(parse_unit("1/s").unwrap(), (1.0, Dim::FREQUENCY));
        assert_eq!(parse_unit("s^-1").unwrap(), (1.0, Dim::FREQUENCY));
        assert_eq!(parse_unit("m/s/s").unwrap().1, Dim::ACCELERATION);
        assert_eq!(parse_unit("kg/m/s").unwrap().1, Dim::VISCOSITY);
        assert_eq!(parse_unit("N*m/rad*s").unwrap().1, Dim::TORSIONAL_DAMPING);
        assert_eq!(parse_unit("kg·m^2").unwrap().1, Dim::INERTIA);
        assert_eq!(parse_unit("(rad/s)^2").unwrap().1, Dim::ANGULAR_ACCELERATION);
        let (s, dm) = parse_unit("mm^2").unwrap();
        assert!((s - 1e-6).abs() < 1e-20 && dm == Dim::AREA);
        let (s, dm) = parse_unit("km/h").unwrap();
        assert!((s - 1.0 / 3.6).abs() < 1e-15 && dm == Dim::SPEED);
        assert_eq!(parse_unit("m^0").unwrap(), (1.0, Dim::DIMENSIONLESS));
        assert!(is_unit_name("rpm") && is_unit_name("%") && !is_unit_name("N*m") && !is_unit_name("pi"));
    }

    #[test]
    fn bare_numbers_are_plain() {
        assert_eq!(q("12"), Quantity::plain(12.0));
        assert_eq!(q("  -1.5e3 "), Quantity::plain(-1500.0));
        assert_eq!(q(".5"), Quantity::plain(0.5));
        assert_eq!(q("800rpm").dim, Some(Dim::ANGULAR_SPEED));
        assert_eq!(q("5 1/s"), Quantity::new(5.0, Dim::FREQUENCY));
    }

    #[test]
    fn unknown_units_point_at_the_name() {
        let e = parse_quantity("2 Je").unwrap_err();
        assert_eq!((e.kind, e.offset, e.len), (ModelErrorKind::BadUnit, 2, 2));
        assert_eq!(e.message, "unknown unit `Je`");
        let e = parse_quantity("3 N*mm/rdd").unwrap_err();
        assert_eq!((e.offset, e.len), (7, 3));
        assert_eq!(e.help.as_deref(), Some("did you mean `rad`?"));
        let e = parse_quantity("  800 rmp").unwrap_err();
        assert_eq!((e.offset, e.len), (6, 3));
        assert_eq!(e.help.as_deref(), Some("did you mean `rpm`?"));
        let e = parse_quantity("5 KG").unwrap_err();
        assert_eq!(e.help.as_deref(), Some("did you mean `kg`? (unit names are case-sensitive)"));
        let e = parse_quantity("5 nm").unwrap_err();
        assert_eq!(e.help.as_deref(), Some("did you mean `Nm`? (unit names are case-sensitive)"));
        let e = parse_quantity("5 m2").unwrap_err();
        assert_eq!(e.help.as_deref(), Some("did you mean `m^2`?"));
        let e = parse_quantity("20 degC").unwrap_err();
        assert!(e.help.unwrap().contains("kelvin"));
        let e = parse_quantity("2 Ωx").unwrap_err();
        assert_eq!((e.offset, e.len), (2, "Ωx".len()));
    }

    #[test]
    fn malformed_units() {
        let e = parse_unit("m/").unwrap_err();
        assert_eq!((e.kind, e.offset, e.len), (ModelErrorKind::BadUnit, 1, 1));
        let e = parse_unit("m^").unwrap_err();
        assert_eq!((e.offset, e.message.as_str()), (1, "expected an integer exponent after `^`"));
        let e = parse_unit("N.m").unwrap_err();
        assert_eq!(e.offset, 1);
        assert!(e.help.unwrap().contains("N*m"));
        let e = parse_unit("(m/s").unwrap_err();
        assert_eq!(e.offset, 0);
        let e = parse_unit("m)").unwrap_err();
        assert_eq!(e.offset, 1);
        assert!(parse_unit("").is_err());
        assert!(parse_unit("m^999").is_err());
        // fuzz/regressions/expr/unit_exponent_overflow.txt: the litre's m^3 to a power
        // whose product with 3 overflows an i32 (a panic with overflow checks, m^2 with
        // a scale of 0 without).
        for text in ["L^812831128", "L^1431655766", "L^-1431655766"] {
            let e = parse_unit(text).unwrap_err();
            assert_eq!((e.offset, e.len, e.message.as_str()), (0, text.len(), "unit exponent is too large"), "{text}");
        }
        let e = parse_unit("m^100*m^100").unwrap_err();
        assert_eq!((e.offset, e.len, e.message.as_str()), (6, 5, "unit exponent is too large"));
        assert!(parse_unit("m^100/m^-100").is_err());
        let e = parse_quantity("rpm").unwrap_err();
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        let e = parse_quantity("1e999 m").unwrap_err();
        assert_eq!(e.message, "number is too large");
    }

    #[test]
    fn unit_words_inside_expressions() {
        assert_eq!(unit_word_len("rpm + w"), 3);
        assert_eq!(unit_word_len("kg*m^2)"), 6);
        assert_eq!(unit_word_len("N*m/rad*x"), 7);
        assert_eq!(unit_word_len("mm*x"), 2);
        assert_eq!(unit_word_len("m/(x)"), 1);
        assert_eq!(unit_word_len("s^-1,"), 4);
        assert_eq!(unit_word_len("m^x"), 1);
        assert_eq!(number_len("1e-3x"), 4);
        assert_eq!(number_len("2em"), 1);
        assert_eq!(number_len(".5"), 2);
        assert_eq!(number_len("2."), 2);
        assert_eq!(number_len("."), 0);
        assert_eq!(number_len("x"), 0);
    }
}
