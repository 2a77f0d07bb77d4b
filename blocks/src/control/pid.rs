//! `pid`: a parallel PID controller with set-point weights, a filtered derivative,
//! output limits with anti-windup and bumpless tracking, continuous or sampled.

use super::{EdgeDetector, Saturation, Trigger};
use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dependencies, Dim, Direction, EventCtx, ModelError, ParamKind,
    ParamSpec, Partials, Ports, Reads, SampleTime, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "pid",
    category: "control",
    summary: "PID controller (parallel form): set-point weights, derivative filter, limits, anti-windup, tracking",
    description: "\
Parallel form with set-point weights b, c (r = setpoint, y = measurement, e = r - y):
  u = Kp (b r - y) + I + D + ff,   dI/dt = Ki e,   D = Kd s/(Tf s + 1) (c r - y)
Tf = 1/N unless Tf is given. ff is the optional `feedforward` input, added before the limits
(seed 000: the clutch pressure controller is feedforward + PID). Continuous (sample_time = 0):
states I and, if Kd != 0, the filter state F with dF/dt = (c r - y - F)/Tf and
D = Kd (c r - y - F)/Tf; F(0) = 0, so a nonzero c r - y at the start gives a derivative kick
(use c = 0 to take the derivative of the measurement only).
Limits: v = Kp (b r - y) + I + D + ff, u = min(max(v, lower), upper). Modes free / at upper /
at lower, fixed during a step: zero crossings v - upper and v - lower locate where v reaches or
leaves a limit; event iteration (ModeCheck) sets the mode from v. Anti-windup while at a limit:
back_calculation: dI/dt = Ki e + (u - v)/Tt (Tt: the tracking time constant; default
sqrt(Ti Td) with Ti = Kp/Ki, Td = Kd/Kp, or Ti without derivative, as Astrom & Hagglund);
clamping (conditional integration): the integrator stops while Ki e pushes further into the
limit (dI/dt = min(Ki e, 0) at upper, max(Ki e, 0) at lower; continuous at e = 0, so no event);
none: dI/dt = Ki e.
Tracking (tracking = true; inputs `track`, `track_enable`): while track_enable > 0.5, u = track
(not limited: it is what the actuator actually receives) and the integrator holds; the change
of track_enable is a zero crossing of track_enable - 0.5 or a jump seen by event iteration. When
tracking ends the integrator is set to I = track - Kp (b r - y) - D - ff, so that v = track at
that instant and u is continuous (bumpless), then the limit mode is set from v.
Discrete (sample_time = Ts > 0, seed 000: 1 ms): hits at t_k = offset + k Ts. At hit k, from
the inputs at t_k:
  P_k = Kp (b r_k - y_k),   D_k = (Tf D_(k-1) + Kd ((c r_k - y_k) - (c r_(k-1) - y_(k-1)))) / (Tf + Ts)
  v_k = P_k + I_k + D_k + ff_k,   u_k = min(max(v_k, lower), upper)   (u_k = track_k while tracking)
  I_(k+1) = I_k + Ts Ki e_k                           (forward Euler; no anti-windup or free)
          = I_k + Ts (Ki e_k + (u_k - v_k)/Tt)        (back_calculation)
          = I_k if u_k != v_k and Ki e_k pushes v further out (clamping)
          = track_k - P_k - D_k - ff_k                (tracking: bumpless at the next hit)
The derivative is backward Euler, so Tf = 0 (N = inf) is allowed and gives the backward
difference Kd (ed_k - ed_(k-1))/Ts; D_(-1) = 0 and ed_(-1) = 0. u_k is held until the next hit;
before the first hit u = min(max(integral0, lower), upper).
All inputs are direct feedthrough.",
    params: &[
        ParamSpec::optional("Kp", ParamKind::Scalar(None), "1", "proportional gain (output unit per input unit)")
            .bounded(Bound::Finite),
        ParamSpec::optional(
            "Ki",
            ParamKind::Scalar(None),
            "0",
            "integral gain (output unit per input unit per second, e.g. \"40 1/s\")",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "Kd",
            ParamKind::Scalar(None),
            "0",
            "derivative gain (output unit per input unit times seconds, e.g. \"0.01 s\")",
        )
        .bounded(Bound::Finite),
        ParamSpec::optional(
            "N",
            ParamKind::Scalar(Some(Dim::FREQUENCY)),
            "100",
            "derivative filter coefficient (1/s), Tf = 1/N; > 0 (inf only when discrete)",
        ),
        ParamSpec::omittable(
            "Tf",
            ParamKind::Scalar(Some(Dim::TIME)),
            "derivative filter time constant (s), instead of N; left out: 1/N; > 0 for a continuous derivative",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("b", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "1", "set-point weight of the P term")
            .bounded(Bound::Finite),
        ParamSpec::optional("c", ParamKind::Scalar(Some(Dim::DIMENSIONLESS)), "1", "set-point weight of the D term")
            .bounded(Bound::Finite),
        ParamSpec::optional("upper", ParamKind::Scalar(None), "inf", "upper output limit (output unit); inf: none"),
        ParamSpec::optional("lower", ParamKind::Scalar(None), "-inf", "lower output limit (output unit); -inf: none"),
        ParamSpec::optional(
            "anti_windup",
            ParamKind::Text { choices: &["back_calculation", "clamping", "none"] },
            "back_calculation",
            "integrator behaviour at a limit",
        ),
        ParamSpec::omittable(
            "Tt",
            ParamKind::Scalar(Some(Dim::TIME)),
            "back-calculation time constant (s); left out (or 0): sqrt(Ti*Td), or Ti = Kp/Ki without derivative",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional("integral0", ParamKind::Scalar(None), "0", "initial integrator value I(0) (output unit)")
            .bounded(Bound::Finite),
        ParamSpec::optional("feedforward", ParamKind::Bool, "false", "add a `feedforward` input before the limits"),
        ParamSpec::optional(
            "tracking",
            ParamKind::Bool,
            "false",
            "add `track` and `track_enable` inputs for bumpless transfer",
        ),
        ParamSpec::optional(
            "sample_time",
            ParamKind::Scalar(Some(Dim::TIME)),
            "0 s",
            "Ts (s): 0 continuous, > 0 discrete (seed 000 controller: \"1 ms\")",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "offset",
            ParamKind::Scalar(Some(Dim::TIME)),
            "0 s",
            "time of the first hit when discrete (s)",
        )
        .bounded(Bound::NonNegative),
    ],
    inputs: &[
        PortDecl::input("setpoint", "r, the reference").feedthrough(),
        PortDecl::input("measurement", "y, the controlled variable (unit of r)").feedthrough(),
        PortDecl::input("feedforward", "ff, added to the output before the limits (feedforward = true)")
            .feedthrough()
            .optional(),
        PortDecl::input("track", "value the output follows while tracking (tracking = true)").feedthrough().optional(),
        PortDecl::input("track_enable", "tracking while > 0.5 (tracking = true)").feedthrough().optional(),
    ],
    outputs: &[PortDecl::output(
        "out",
        "u, the controller output, in the unit of the limits, the feedforward or Kp times the error",
    )],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const SETPOINT: Input = Input::named(&SPEC, "setpoint");
const MEASUREMENT: Input = Input::named(&SPEC, "measurement");
const FEEDFORWARD: Input = Input::named(&SPEC, "feedforward");
const TRACK: Input = Input::named(&SPEC, "track");
const TRACK_ENABLE: Input = Input::named(&SPEC, "track_enable");
const OUT: Output = Output::named(&SPEC, "out");
const STATE_INTEGRAL: usize = 0;
const STATE_FILTER: usize = 1;
// Their number depends on the limits, tracking and sampling, so the spec declares none:
// the limit pair when limited, then tracking's (see `Pid::track_zc`).
const ZC_UPPER: ZeroCrossing = ZeroCrossing::nth(0);
const ZC_LOWER: ZeroCrossing = ZeroCrossing::nth(1);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AntiWindup {
    BackCalculation,
    Clamping,
    None,
}

/// Gains and limits, shared by both forms.
#[derive(Debug, Clone, Copy)]
struct Law {
    kp: f64,
    ki: f64,
    kd: f64,
    tf: f64,
    b: f64,
    c: f64,
    upper: f64,
    lower: f64,
    anti_windup: AntiWindup,
    tt: f64,
}

impl Law {
    fn limited(&self) -> bool {
        self.upper.is_finite() || self.lower.is_finite()
    }

    fn has_derivative(&self) -> bool {
        self.kd != 0.0
    }

    fn clamp(&self, v: f64) -> f64 {
        v.max(self.lower).min(self.upper)
    }

    /// Integrator rate at a limit (or free), given Ki e and v - u.
    fn integrator_rate(&self, ki_e: f64, saturation: Saturation, v_minus_u: f64) -> f64 {
        match (saturation, self.anti_windup) {
            (Saturation::Free, _) | (_, AntiWindup::None) => ki_e,
            (_, AntiWindup::BackCalculation) => ki_e - v_minus_u / self.tt,
            (Saturation::Upper, AntiWindup::Clamping) => ki_e.min(0.0),
            (Saturation::Lower, AntiWindup::Clamping) => ki_e.max(0.0),
        }
    }
}

/// Which optional inputs the instance has (each keeps its slot either way).
#[derive(Debug, Clone, Copy)]
struct OptionalInputs {
    feedforward: bool,
    /// `track` and `track_enable`.
    tracking: bool,
}

impl OptionalInputs {
    fn feedforward(&self, u: &[f64]) -> f64 {
        if self.feedforward {
            u[FEEDFORWARD]
        } else {
            0.0
        }
    }
}

/// The discrete controller's memory between hits.
#[derive(Debug, Clone, Copy)]
struct Sampled {
    period: SampleTime,
    integral: f64,
    derivative: f64,
    /// c r - y at the previous hit.
    derivative_error: f64,
    held: f64,
    /// Values of the current hit, computed by `sample_outputs` for `sample_update`.
    pending: Hit,
}

#[derive(Debug, Clone, Copy, Default)]
struct Hit {
    error: f64,
    proportional: f64,
    derivative: f64,
    derivative_error: f64,
    feedforward: f64,
    unlimited: f64,
    output: f64,
    tracking: Option<f64>,
}

#[derive(Clone)]
struct Pid {
    law: Law,
    inputs: OptionalInputs,
    integral0: f64,
    /// `Some` when discrete.
    sampled: Option<Sampled>,
    saturation: Saturation,
    tracking: bool,
    track_edge: EdgeDetector,
    /// The output's unit where its parameters say it (the limits', `integral0`'s), else
    /// `None`: then it is Kp's times the measurement's.
    written_unit: Option<SignalUnit>,
    kp_unit: SignalUnit,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let (kp, ki, kd) = (ctx.scalar("Kp")?, ctx.scalar("Ki")?, ctx.scalar("Kd")?);
    let ts = ctx.scalar("sample_time")?;
    let offset = ctx.scalar("offset")?;
    let discrete = ts > 0.0;
    let tf_given = ctx.optional_scalar("Tf")?;
    if ctx.is_set("N") && tf_given.is_some() {
        return Err(ctx.error("Tf", "give either N or Tf (Tf = 1/N), not both"));
    }
    let tf = match tf_given {
        Some(tf) => tf,
        None => {
            // N may be inf (Tf = 0, for a discrete derivative), which no bound admits.
            let n = ctx.scalar("N")?;
            if n.is_nan() || n <= 0.0 {
                return Err(ctx.error("N", format!("the filter coefficient N must be > 0, found {n} 1/s")));
            }
            1.0 / n
        }
    };
    if kd != 0.0 && !discrete && tf <= 0.0 {
        let name = if tf_given.is_some() { "Tf" } else { "N" };
        return Err(ctx
            .error(name, "a continuous derivative needs a filter: Tf > 0 (finite N)")
            .with_help("set N (e.g. 100 1/s) or Tf, or sample the controller (sample_time > 0)"));
    }
    let (upper, lower) = (ctx.scalar("upper")?, ctx.scalar("lower")?);
    if upper.is_nan() || lower.is_nan() || lower >= upper {
        return Err(ctx.error("lower", format!("the lower limit {lower} must be below the upper limit {upper}")));
    }
    let anti_windup = match ctx.text("anti_windup")? {
        "back_calculation" => AntiWindup::BackCalculation,
        "clamping" => AntiWindup::Clamping,
        _ => AntiWindup::None,
    };
    // Left out or 0: derived from the gains (below), as before Tt was omittable.
    let mut tt = ctx.optional_scalar("Tt")?.unwrap_or(0.0);
    let limited = upper.is_finite() || lower.is_finite();
    if tt == 0.0 && anti_windup == AntiWindup::BackCalculation && limited && ki != 0.0 {
        let ti = kp / ki;
        let td = if kp != 0.0 { kd / kp } else { 0.0 };
        tt = if ti > 0.0 && td > 0.0 { (ti * td).sqrt() } else { ti };
        if !(tt > 0.0 && tt.is_finite()) {
            return Err(ctx
                .error("Tt", "cannot derive the back-calculation time constant Tt from Kp/Ki (they need the same sign)")
                .with_help("set Tt, e.g. Tt = \"0.1 s\""));
        }
    }
    // Without integral action and without a given Tt there is nothing to wind up and no
    // time constant to unwind it with (back-calculation would divide by Tt = 0).
    let anti_windup = if anti_windup == AntiWindup::BackCalculation && tt == 0.0 && ki == 0.0 {
        AntiWindup::None
    } else {
        anti_windup
    };
    let integral0 = ctx.scalar("integral0")?;
    let (b, c) = (ctx.scalar("b")?, ctx.scalar("c")?);
    let law = Law { kp, ki, kd, tf, b, c, upper, lower, anti_windup, tt };
    let inputs = OptionalInputs { feedforward: ctx.boolean("feedforward")?, tracking: ctx.boolean("tracking")? };
    let sampled = discrete.then(|| Sampled {
        period: SampleTime { period_s: ts, offset_s: offset },
        integral: integral0,
        derivative: 0.0,
        derivative_error: 0.0,
        held: law.clamp(integral0),
        pending: Hit::default(),
    });
    let written_unit = Some(crate::units::of_values(ctx, &["upper", "lower", "integral0"])?)
        .filter(|u| u.dim != blocksim_engine::Dim::DIMENSIONLESS);
    Ok(Box::new(Pid {
        written_unit,
        kp_unit: ctx.unit_of("Kp")?,
        law,
        inputs,
        integral0,
        sampled,
        saturation: Saturation::Free,
        tracking: false,
        track_edge: EdgeDetector::new(Trigger::Either, 0.5),
    }))
}

impl Pid {
    fn filtered(&self) -> bool {
        self.sampled.is_none() && self.law.has_derivative()
    }

    /// Index of the tracking zero crossing, after the limit ones.
    fn track_zc(&self) -> ZeroCrossing {
        ZeroCrossing::nth(if self.law.limited() { 2 } else { 0 })
    }

    /// P + D + ff of the continuous form (everything in v but the integrator).
    fn continuous_terms(&self, x: &[f64], u: &[f64]) -> f64 {
        let law = &self.law;
        let (r, y) = (u[SETPOINT], u[MEASUREMENT]);
        let mut terms = law.kp * (law.b * r - y) + self.inputs.feedforward(u);
        if self.filtered() {
            terms += law.kd * (law.c * r - y - x[STATE_FILTER]) / law.tf;
        }
        terms
    }

    fn unlimited(&self, x: &[f64], u: &[f64]) -> f64 {
        x[STATE_INTEGRAL] + self.continuous_terms(x, u)
    }

    fn output_from(&self, v: f64, u: &[f64]) -> f64 {
        if self.tracking {
            return if self.inputs.tracking { u[TRACK] } else { v };
        }
        match self.saturation {
            Saturation::Free => v,
            Saturation::Upper => self.law.upper,
            Saturation::Lower => self.law.lower,
        }
    }

    /// The discrete law at one hit.
    fn hit(&self, s: &Sampled, u: &[f64]) -> Hit {
        let law = &self.law;
        let (r, y) = (u[SETPOINT], u[MEASUREMENT]);
        let derivative_error = law.c * r - y;
        let derivative = if law.has_derivative() {
            (law.tf * s.derivative + law.kd * (derivative_error - s.derivative_error)) / (law.tf + s.period.period_s)
        } else {
            0.0
        };
        let proportional = law.kp * (law.b * r - y);
        let feedforward = self.inputs.feedforward(u);
        let unlimited = proportional + s.integral + derivative + feedforward;
        let tracking = (self.inputs.tracking && u[TRACK_ENABLE] > 0.5).then(|| u[TRACK]);
        let output = tracking.unwrap_or_else(|| law.clamp(unlimited));
        Hit { error: r - y, proportional, derivative, derivative_error, feedforward, unlimited, output, tracking }
    }

    fn set_saturation(&mut self, ev: &mut EventCtx, upper_side: f64, lower_side: f64) {
        let mode = if upper_side > 0.0 {
            Saturation::Upper
        } else if lower_side < 0.0 {
            Saturation::Lower
        } else {
            Saturation::Free
        };
        if mode != self.saturation {
            self.saturation = mode;
            ev.changed(match mode {
                Saturation::Upper => "at upper limit",
                Saturation::Lower => "at lower limit",
                Saturation::Free => "within limits",
            });
        }
    }
}

/// `z` as the mode should see it at a located crossing that stopped exactly on the root:
/// the side it crossed to.
fn side(ev: &EventCtx, index: ZeroCrossing, z: f64) -> f64 {
    match ev.cause {
        blocksim_engine::EventCause::ZeroCrossing { index: i, direction } if i == index && z == 0.0 => {
            if direction == Direction::Rising {
                f64::MIN_POSITIVE
            } else {
                -f64::MIN_POSITIVE
            }
        }
        _ => z,
    }
}

impl Block for Pid {
    /// The output is in the unit of its limits or initial integral where they are written
    /// with one (`upper = "20 bar"`), else the feedforward's, else Kp's times the error's
    /// (the setpoint's or the measurement's).
    fn infer_units(&self, inputs: &[Option<SignalUnit>], outputs: &mut [Option<SignalUnit>]) {
        let feedforward = if self.inputs.feedforward { inputs[FEEDFORWARD.index()] } else { None };
        let error = inputs[SETPOINT.index()].or(inputs[MEASUREMENT.index()]);
        let proportional = error.and_then(|u| self.kp_unit.times(u));
        outputs[OUT.index()] = self.written_unit.or(feedforward).or(proportional);
    }
    fn ports(&self, spec: &BlockSpec) -> Ports {
        Ports::declared(spec)
            .without(FEEDFORWARD, self.inputs.feedforward)
            .without(TRACK, self.inputs.tracking)
            .without(TRACK_ENABLE, self.inputs.tracking)
    }

    fn num_states(&self) -> usize {
        match (self.sampled.is_some(), self.filtered()) {
            (true, _) => 0,
            (false, false) => 1,
            (false, true) => 2,
        }
    }

    fn state_names(&self) -> Vec<String> {
        let names = ["integral", "derivative_filter"];
        names[..self.num_states()].iter().map(|s| s.to_string()).collect()
    }

    fn initial_states(&self, x0: &mut [f64]) {
        x0.iter_mut().for_each(|x| *x = 0.0);
        if let Some(x) = x0.first_mut() {
            *x = self.integral0;
        }
    }

    fn reads_time(&self) -> bool {
        false
    }

    /// Sampled, the output holds what the last hit computed: between hits it reads
    /// nothing (the evaluation order still has the inputs ready for the hits).
    fn mode_dependencies(&self, ports: &Ports) -> Option<Dependencies> {
        self.sampled
            .is_some()
            .then(|| Dependencies::from_lists(vec![Reads::default(); ports.outputs.len()], Vec::new()))
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        y[OUT] = match &self.sampled {
            Some(s) => s.held,
            None => self.output_from(self.unlimited(ctx.x, ctx.u), ctx.u),
        };
    }

    fn derivatives(&self, ctx: &Ctx, dx: &mut [f64]) {
        if self.sampled.is_some() {
            return;
        }
        let law = &self.law;
        let (r, y) = (ctx.u[SETPOINT], ctx.u[MEASUREMENT]);
        dx[STATE_INTEGRAL] = if self.tracking {
            0.0
        } else {
            let v = self.unlimited(ctx.x, ctx.u);
            law.integrator_rate(law.ki * (r - y), self.saturation, v - self.output_from(v, ctx.u))
        };
        if self.filtered() {
            dx[STATE_FILTER] = (law.c * r - y - ctx.x[STATE_FILTER]) / law.tf;
        }
    }

    fn partials(&self, ctx: &Ctx, p: &mut Partials) -> bool {
        if self.sampled.is_some() {
            return true;
        }
        let law = &self.law;
        let (ni, nx) = (p.n_inputs, p.n_states);
        let (col_r, col_y) = (SETPOINT.index(), MEASUREMENT.index());
        let row_out = OUT.index() * ni;
        // dv/d(inputs) and dv/d(states).
        let mut dv_dr = law.kp * law.b;
        let mut dv_dy = -law.kp;
        if self.filtered() {
            dv_dr += law.kd * law.c / law.tf;
            dv_dy -= law.kd / law.tf;
        }
        let dv_dfilter = -law.kd / law.tf;
        let free = !self.tracking && self.saturation == Saturation::Free;
        if self.tracking {
            if self.inputs.tracking {
                p.dy_du[row_out + TRACK.index()] = 1.0;
            }
        } else if free {
            p.dy_du[row_out + col_r] = dv_dr;
            p.dy_du[row_out + col_y] = dv_dy;
            if self.inputs.feedforward {
                p.dy_du[row_out + FEEDFORWARD.index()] = 1.0;
            }
            p.dy_dx[OUT.index() * nx + STATE_INTEGRAL] = 1.0;
            if self.filtered() {
                p.dy_dx[OUT.index() * nx + STATE_FILTER] = dv_dfilter;
            }
        }
        if !self.tracking {
            let ki_e = law.ki * (ctx.u[SETPOINT] - ctx.u[MEASUREMENT]);
            let row = STATE_INTEGRAL;
            let (integrating, back_gain) = match (self.saturation, law.anti_windup) {
                (Saturation::Free, _) | (_, AntiWindup::None) => (true, 0.0),
                (_, AntiWindup::BackCalculation) => (true, 1.0 / law.tt),
                (Saturation::Upper, AntiWindup::Clamping) => (ki_e < 0.0, 0.0),
                (Saturation::Lower, AntiWindup::Clamping) => (ki_e > 0.0, 0.0),
            };
            if integrating {
                p.df_du[row * ni + col_r] = law.ki;
                p.df_du[row * ni + col_y] = -law.ki;
            }
            if back_gain != 0.0 {
                // d/d(.) of -(v - u)/Tt with u constant at the limit.
                p.df_du[row * ni + col_r] -= back_gain * dv_dr;
                p.df_du[row * ni + col_y] -= back_gain * dv_dy;
                if self.inputs.feedforward {
                    p.df_du[row * ni + FEEDFORWARD.index()] = -back_gain;
                }
                p.df_dx[row * nx + STATE_INTEGRAL] = -back_gain;
                if self.filtered() {
                    p.df_dx[row * nx + STATE_FILTER] = -back_gain * dv_dfilter;
                }
            }
        }
        if self.filtered() {
            let row = STATE_FILTER;
            p.df_du[row * ni + col_r] = law.c / law.tf;
            p.df_du[row * ni + col_y] = -1.0 / law.tf;
            p.df_dx[row * nx + STATE_FILTER] = -1.0 / law.tf;
        }
        true
    }

    fn num_zero_crossings(&self) -> usize {
        if self.sampled.is_some() {
            return 0;
        }
        2 * usize::from(self.law.limited()) + usize::from(self.inputs.tracking)
    }

    fn zero_crossing_direction(&self, _index: usize) -> Direction {
        Direction::Both
    }

    fn zero_crossing_name(&self, index: usize) -> Option<String> {
        let name = match ZeroCrossing::nth(index) {
            i if self.inputs.tracking && i == self.track_zc() => "track_enable",
            ZC_UPPER if self.law.limited() => "upper_limit",
            ZC_LOWER if self.law.limited() => "lower_limit",
            _ => return None,
        };
        Some(name.to_string())
    }

    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        if self.law.limited() {
            let v = self.unlimited(ctx.x, ctx.u);
            z[ZC_UPPER] = v - self.law.upper;
            z[ZC_LOWER] = v - self.law.lower;
        }
        if self.inputs.tracking {
            z[self.track_zc()] = self.track_edge.zero_crossing(ctx.u[TRACK_ENABLE]);
        }
    }

    fn has_modes(&self) -> bool {
        self.sampled.is_none() && (self.law.limited() || self.inputs.tracking)
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if self.sampled.is_some() {
            return;
        }
        if self.inputs.tracking {
            let index = self.track_zc();
            self.track_edge.edge(ev, index, ev.u[TRACK_ENABLE]);
            let tracking = self.track_edge.is_high();
            if tracking != self.tracking {
                self.tracking = tracking;
                if tracking {
                    ev.changed("tracking");
                } else {
                    // Bumpless: the integrator takes up whatever makes v equal the tracked value.
                    let integral = ev.u[TRACK] - self.continuous_terms(ev.x, ev.u);
                    ev.x[STATE_INTEGRAL] = integral;
                    ev.changed(format!("active (bumpless: integral = {integral})"));
                }
            }
        }
        if self.law.limited() && !self.tracking {
            let v = self.unlimited(ev.x, ev.u);
            let upper_side = side(ev, ZC_UPPER, v - self.law.upper);
            let lower_side = side(ev, ZC_LOWER, v - self.law.lower);
            self.set_saturation(ev, upper_side, lower_side);
        }
    }

    fn sample_time(&self) -> Option<SampleTime> {
        self.sampled.map(|s| s.period)
    }

    fn sample_outputs(&mut self, ctx: &Ctx, y: &mut [f64]) {
        let Some(s) = self.sampled else {
            self.outputs(ctx, y);
            return;
        };
        let hit = self.hit(&s, ctx.u);
        if let Some(s) = self.sampled.as_mut() {
            s.pending = hit;
            s.held = hit.output;
        }
        y[OUT] = hit.output;
    }

    fn sample_update(&mut self, _ctx: &Ctx) {
        let law = self.law;
        let Some(s) = self.sampled.as_mut() else { return };
        let hit = s.pending;
        s.integral = match hit.tracking {
            Some(track) => track - hit.proportional - hit.derivative - hit.feedforward,
            None => {
                let ki_e = law.ki * hit.error;
                let excess = hit.unlimited - hit.output;
                let rate = match law.anti_windup {
                    AntiWindup::BackCalculation if excess != 0.0 => ki_e - excess / law.tt,
                    AntiWindup::Clamping if excess * ki_e > 0.0 => 0.0,
                    _ => ki_e,
                };
                s.integral + s.period.period_s * rate
            }
        };
        s.derivative = hit.derivative;
        s.derivative_error = hit.derivative_error;
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{build, build_error, event, outputs, settle, zero_crossings};
    use super::*;
    use blocksim_engine::ports::PortRole;
    use blocksim_engine::EventCause;

    fn deriv(b: &dyn Block, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut dx = vec![f64::NAN; x.len()];
        b.derivatives(&Ctx { t: 0.0, x, u }, &mut dx);
        dx
    }

    #[test]
    fn parallel_form_with_weights_and_filter() {
        let b = build(&TYPE, "Kp = 2\nKi = 3\nKd = 0.5\nN = 10\nb = 0.5\nc = 0");
        assert_eq!(b.num_states(), 2);
        assert_eq!(b.state_names(), ["integral", "derivative_filter"]);
        assert!(!b.has_modes());
        let (x, u) = ([0.25, -0.1], [1.0, 0.4]);
        // u = 2 (0.5*1 - 0.4) + 0.25 + 0.5 * 10 * (0*1 - 0.4 + 0.1) = 0.2 + 0.25 - 1.5
        assert!((outputs(&SPEC, b.as_ref(), 0.0, &x, &u)[0] - (-1.05)).abs() < 1e-12);
        let dx = deriv(b.as_ref(), &x, &u);
        assert!((dx[0] - 3.0 * 0.6).abs() < 1e-12, "Ki e with e = r - y, unweighted");
        assert!((dx[1] - 10.0 * (-0.4 + 0.1)).abs() < 1e-12);
    }

    #[test]
    fn analytic_partials_match_differences() {
        for params in [
            "Kp = 2\nKi = 3\nKd = 0.5\nN = 10\nb = 0.7\nc = 0.3\nfeedforward = true",
            "Kp = 2\nKi = 3\nKd = 0.5\nN = 10\nupper = 0.1\nfeedforward = true",
            "Kp = 2\nKi = 3\nupper = 0.1\nanti_windup = \"clamping\"\nfeedforward = true",
        ] {
            let mut b = build(&TYPE, params);
            let nx = b.num_states();
            let mut x = vec![0.3; nx];
            // Every input keeps its slot: track and track_enable are absent (they read 0).
            let u = [1.0, 0.2, 0.05, 0.0, 0.0];
            settle(b.as_mut(), 0.0, &mut x, &u);
            let mut p = Partials::new(nx, 5, 1);
            assert!(b.partials(&Ctx { t: 0.0, x: &x, u: &u }, &mut p));
            let h = 1e-7;
            for j in 0..5 {
                let mut up = u;
                up[j] += h;
                let d = (deriv(b.as_ref(), &x, &up)[0] - deriv(b.as_ref(), &x, &u)[0]) / h;
                assert!((d - p.df_du[j]).abs() < 1e-5, "{params}: df0/du{j} {d} vs {}", p.df_du[j]);
                let d = (outputs(&SPEC, b.as_ref(), 0.0, &x, &up)[0] - outputs(&SPEC, b.as_ref(), 0.0, &x, &u)[0]) / h;
                assert!((d - p.dy_du[j]).abs() < 1e-5, "{params}: dy/du{j} {d} vs {}", p.dy_du[j]);
            }
            for j in 0..nx {
                let mut xp = x.clone();
                xp[j] += h;
                for i in 0..nx {
                    let d = (deriv(b.as_ref(), &xp, &u)[i] - deriv(b.as_ref(), &x, &u)[i]) / h;
                    assert!((d - p.df_dx[i * nx + j]).abs() < 1e-5, "{params}: df{i}/dx{j}");
                }
            }
        }
    }

    #[test]
    fn a_limited_controller_without_integral_action_has_no_windup_to_unwind() {
        // Ki = 0 and Tt left out: back-calculation has no Tt (it used to give dI/dt = -inf).
        let mut b = build(&TYPE, "Kp = 1\nupper = 1");
        let mut x = vec![0.0; b.num_states()];
        let u = [2.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(settle(b.as_mut(), 0.0, &mut x, &u), ["at upper limit"]);
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &x, &u)[0], 1.0);
        assert!(deriv(b.as_ref(), &x, &u).iter().all(|d| *d == 0.0), "{:?}", deriv(b.as_ref(), &x, &u));
    }

    #[test]
    fn limits_are_modes_with_back_calculation() {
        let mut b = build(&TYPE, "Kp = 1\nKi = 4\nupper = 1\nlower = -1");
        assert!(b.has_modes());
        assert_eq!(b.num_zero_crossings(), 2);
        let names: Vec<_> = (0..2).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["upper_limit", "lower_limit"]);
        assert_eq!(b.zero_crossing_name(ZC_UPPER.index()).as_deref(), Some("upper_limit"));
        let mut x = [0.5];
        let u = [2.0, 0.0];
        // v = 2 + 0.5 = 2.5 > 1: free until the event says otherwise.
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &x, &u)[0], 2.5);
        assert_eq!(zero_crossings(&SPEC, b.as_ref(), 0.0, &x, &u), vec![1.5, 3.5]);
        assert_eq!(settle(b.as_mut(), 0.0, &mut x, &u), ["at upper limit"]);
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0, &x, &u)[0], 1.0);
        // Tt = Ti = Kp/Ki = 0.25 s: dI/dt = 4*2 + (1 - 2.5)/0.25 = 2.
        assert!((deriv(b.as_ref(), &x, &u)[0] - 2.0).abs() < 1e-12);
        let falling = EventCause::ZeroCrossing { index: ZC_UPPER, direction: Direction::Falling };
        let u_back = [1.0, 0.0];
        assert_eq!(event(b.as_mut(), 1.0, falling, &mut [0.0], &u_back), ["within limits"], "v = 1 exactly");
        assert_eq!(outputs(&SPEC, b.as_ref(), 1.0, &[0.0], &u_back)[0], 1.0);
        assert_eq!(settle(b.as_mut(), 1.0, &mut [0.0], &[-3.0, 0.0]), ["at lower limit"]);
    }

    #[test]
    fn clamping_stops_only_outward_integration() {
        let mut b = build(&TYPE, "Kp = 1\nKi = 4\nupper = 1\nanti_windup = \"clamping\"");
        let mut x = [0.5];
        settle(b.as_mut(), 0.0, &mut x, &[2.0, 0.0]);
        assert_eq!(deriv(b.as_ref(), &x, &[2.0, 0.0])[0], 0.0, "e > 0 pushes into the upper limit");
        assert_eq!(deriv(b.as_ref(), &x, &[2.0, 2.5])[0], -2.0, "e < 0 integrates (still saturated by mode)");
        let none = build(&TYPE, "Kp = 1\nKi = 4\nupper = 1\nanti_windup = \"none\"");
        let mut none = none;
        settle(none.as_mut(), 0.0, &mut x, &[2.0, 0.0]);
        assert_eq!(deriv(none.as_ref(), &x, &[2.0, 0.0])[0], 8.0);
    }

    #[test]
    fn tracking_is_bumpless() {
        let mut b = build(&TYPE, "Kp = 2\nKi = 1\nKd = 0.1\nN = 20\ntracking = true");
        let ports = b.ports(&SPEC);
        let names: Vec<_> = ports.inputs.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["setpoint", "measurement", "feedforward", "track", "track_enable"], "fixed slots");
        let connectable: Vec<_> = ports.inputs.iter().filter(|p| p.is_connectable()).map(|p| p.name.as_str()).collect();
        assert_eq!(connectable, ["setpoint", "measurement", "track", "track_enable"]);
        assert_eq!(ports.inputs[FEEDFORWARD.index()].role, PortRole::Absent);
        assert_eq!(b.num_zero_crossings(), 1);
        assert_eq!(b.zero_crossing_name(0).as_deref(), Some("track_enable"), "no limits: tracking's is the only one");
        let mut x = [0.0, 0.2];
        assert!(settle(b.as_mut(), 0.0, &mut x, &[1.0, 0.5, 0.0, 7.0, 0.0]).is_empty());
        assert_eq!(settle(b.as_mut(), 1.0, &mut x, &[1.0, 0.5, 0.0, 7.0, 1.0]), ["tracking"]);
        assert_eq!(outputs(&SPEC, b.as_ref(), 1.0, &x, &[1.0, 0.5, 0.0, 7.0, 1.0])[0], 7.0);
        assert_eq!(deriv(b.as_ref(), &x, &[1.0, 0.5, 0.0, 7.0, 1.0])[0], 0.0, "integrator holds");
        let u_back = [1.0, 0.3, 0.0, 6.5, 0.0];
        let msgs = settle(b.as_mut(), 2.0, &mut x, &u_back);
        assert_eq!(msgs.len(), 1, "{msgs:?}");
        assert!(msgs[0].starts_with("active"), "{msgs:?}");
        let after = outputs(&SPEC, b.as_ref(), 2.0, &x, &u_back)[0];
        assert!((after - 6.5).abs() < 1e-12, "output continuous at the switch: {after}");
    }

    #[test]
    fn tracking_from_the_start_then_saturated_release() {
        let mut b = build(&TYPE, "Kp = 1\nKi = 2\nupper = 5\ntracking = true");
        assert_eq!(b.num_zero_crossings(), 3, "two limits, then track_enable");
        let names: Vec<_> = (0..3).map(|i| b.zero_crossing_name(i).unwrap()).collect();
        assert_eq!(names, ["upper_limit", "lower_limit", "track_enable"]);
        let mut x = [0.0];
        assert_eq!(settle(b.as_mut(), 0.0, &mut x, &[1.0, 0.0, 0.0, 9.0, 1.0]), ["tracking"], "enabled at the start");
        let tracking = outputs(&SPEC, b.as_ref(), 0.0, &x, &[1.0, 0.0, 0.0, 9.0, 1.0])[0];
        assert_eq!(tracking, 9.0, "not limited while tracking");
        // Released with the tracked value above the limit: v = 9, so the limit mode follows.
        let msgs = settle(b.as_mut(), 1.0, &mut x, &[1.0, 0.0, 0.0, 9.0, 0.0]);
        assert_eq!(msgs.len(), 2, "{msgs:?}");
        assert_eq!(x[0], 8.0, "I = track - Kp e");
        assert_eq!(msgs[1], "at upper limit");
        assert_eq!(outputs(&SPEC, b.as_ref(), 1.0, &x, &[1.0, 0.0, 0.0, 9.0, 0.0])[0], 5.0);
    }

    #[test]
    fn discrete_difference_equations() {
        let mut b = build(&TYPE, "Kp = 2\nKi = 10\nKd = 0.01\nTf = \"2 ms\"\nsample_time = \"1 ms\"\nupper = 3");
        assert_eq!(b.num_states(), 0);
        assert_eq!(b.sample_time(), Some(SampleTime { period_s: 1e-3, offset_s: 0.0 }));
        assert!(!b.has_modes());
        let hit = |b: &mut Box<dyn Block>, r: f64, y: f64| {
            let mut out = [f64::NAN];
            b.sample_outputs(&Ctx { t: 0.0, x: &[], u: &[r, y] }, &mut out);
            b.sample_update(&Ctx { t: 0.0, x: &[], u: &[f64::NAN, f64::NAN] });
            out[0]
        };
        // k = 0: e = 1, D = (0 + 0.01*(1 - 0))/(0.003) = 3.3333, v = 2 + 0 + 3.3333 > 3: limited.
        let u0 = hit(&mut b, 1.0, 0.0);
        assert_eq!(u0, 3.0);
        assert_eq!(outputs(&SPEC, b.as_ref(), 0.0005, &[], &[9.0, 9.0])[0], 3.0, "held between hits");
        let inputs = b.ports(&SPEC).inputs.len();
        crate::driveline::testing::assert_mode_dependencies_hold(b.as_ref(), &SPEC, &[], &vec![0.5; inputs]);
        // Back-calculation, Tt = sqrt(Ti Td) = sqrt(0.2 * 0.005): I1 = 1e-3 (10 - (5.3333 - 3)/Tt).
        let d0 = 0.01 / 0.003;
        let tt = (0.2f64 * 0.005).sqrt();
        let i1 = 1e-3 * (10.0 - (2.0 + d0 - 3.0) / tt);
        // k = 1: e = 0.5, D = (0.002 d0 + 0.01 (0.5 - 1))/0.003.
        let d1 = (0.002 * d0 + 0.01 * (0.5 - 1.0)) / 0.003;
        let u1 = hit(&mut b, 1.0, 0.5);
        assert!((u1 - (1.0 + i1 + d1)).abs() < 1e-12, "{u1} vs {}", 1.0 + i1 + d1);
    }

    #[test]
    fn discrete_tracking_sets_the_next_integral() {
        let mut b = build(&TYPE, "Kp = 2\nKi = 10\nsample_time = 0.01\ntracking = true");
        let hit = |b: &mut Box<dyn Block>, u: [f64; 5]| {
            let mut out = [f64::NAN];
            b.sample_outputs(&Ctx { t: 0.0, x: &[], u: &u }, &mut out);
            b.sample_update(&Ctx { t: 0.0, x: &[], u: &u });
            out[0]
        };
        assert_eq!(hit(&mut b, [1.0, 0.0, 0.0, 4.0, 1.0]), 4.0);
        assert!((hit(&mut b, [1.0, 0.0, 0.0, 4.0, 0.0]) - 4.0).abs() < 1e-12, "bumpless at the switch");
        // Then it integrates: I = 4 - 2 + 0.01*10*1.
        assert!((hit(&mut b, [1.0, 0.0, 0.0, 4.0, 0.0]) - (2.0 + 2.0 + 0.1)).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(build_error(&TYPE, "Kd = 1\nN = \"inf\"").contains("filter"));
        assert!(build_error(&TYPE, "Kd = 1\nTf = 0").contains("filter"));
        assert!(build_error(&TYPE, "N = 10\nTf = 0.1").contains("not both"));
        assert!(build_error(&TYPE, "N = 0").contains("N"));
        assert!(build_error(&TYPE, "upper = 1\nlower = 2").contains("below"));
        let e = build_error(&TYPE, "sample_time = -1");
        assert!(e.contains("parameter `sample_time` of block `test` must be >= 0, not -1"), "{e}");
        let e = build_error(&TYPE, "Kp = \"inf\"");
        assert!(e.contains("parameter `Kp` of block `test` must be finite, not inf"), "{e}");
        assert!(build_error(&TYPE, "Kp = -1\nKi = 1\nupper = 1").contains("Tt"));
        for (params, refused) in [
            ("Ki = \"-inf\"", "parameter `Ki` of block `test` must be finite, not -inf"),
            ("Kd = \"inf\"\nsample_time = 0.001", "parameter `Kd` of block `test` must be finite, not inf"),
            ("Tf = -0.1", "parameter `Tf` of block `test` must be >= 0, not -0.1"),
            ("Tf = \"inf\"", "parameter `Tf` of block `test` must be >= 0, not inf"),
            ("Tt = -1\nKi = 1\nupper = 1", "parameter `Tt` of block `test` must be >= 0, not -1"),
            ("offset = -1\nsample_time = 0.001", "parameter `offset` of block `test` must be >= 0, not -1"),
            ("integral0 = \"inf\"", "parameter `integral0` of block `test` must be finite, not inf"),
            ("b = \"inf\"", "parameter `b` of block `test` must be finite, not inf"),
            ("c = \"-inf\"", "parameter `c` of block `test` must be finite, not -inf"),
        ] {
            let e = build_error(&TYPE, params);
            assert!(e.contains(refused), "{params}: {e}");
        }
        // Limits may be infinite (none), Kp and Ki of either sign, and Tt = 0 written is
        // the same as left out (derived from the gains).
        let _ = build(&TYPE, "Kp = -2\nKi = -4\nupper = \"inf\"\nlower = \"-inf\"");
        let _ = build(&TYPE, "Kp = 1\nKi = 4\nupper = 1\nTt = 0");
        let _ = build(&TYPE, "Kd = 1\nN = \"inf\"\nsample_time = 0.001");
        // Discrete derivative without filter is a backward difference.
        let _ = build(&TYPE, "Kd = 1\nTf = 0\nsample_time = 0.001");
    }
}
