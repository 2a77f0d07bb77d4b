//! `self_energizing_actuator`: the pinion and inclined-rack clutch actuator of seed 003
//! (eq. 1-4, 8), as a map from the motor angle to the clutch normal force, the clutch
//! torque and the reaction torque on the motor.

use blocksim_engine::ports::{Input, Output, PortDecl, ZeroCrossing, ZeroCrossingDecl};
use blocksim_engine::{
    Block, BlockSpec, BlockType, Bound, BuildCtx, Ctx, Dim, Direction, EventCause, EventCtx, ModelError, ParamKind,
    ParamSpec, Partials, SignalUnit,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "self_energizing_actuator",
    category: "actuators",
    summary: "Self-energizing dry-clutch actuator (pinion on inclined racks): motor angle in, normal force, \
              clutch torque and motor reaction torque out",
    description: "Seed 003, eq. 1-4 and 8. The pressure plate turns by theta_a = theta_m / N_ae and, on racks \
        inclined at alpha, advances axially by x = lead theta_m with lead = 2 rp tan(alpha) / N_ae, the \
        travel that makes the rack reaction of eq. 1-3 (2 rp F_p sin(alpha), F_p = F_n / cos(alpha), eq. 2) \
        do the work F_n dx.\n\
        Modes disengaged / in contact. Disengaged (x < gap): F_n = 0, T_c = 0 (eq. 1 and 3, first case). \
        In contact: F_n = k_contact (x - gap), the clutch cushion spring standing in for the seed's \
        calibrated table F_n(theta_m); T_c = s mu Rc F_n (eq. 8 with the sign of the slip, eq. 25), and the \
        torque the actuator exerts against the motor is (eq. 3, second case)\n\
        load_torque = (2 rp tan(alpha) / N_ae) F_n - T_c / N_ae,\n\
        the clutch torque fed back through the pressure plate (self-energizing for s = +1, de-energizing \
        for s = -1). With self_energizing = false the T_c term is left out (the seed's non-energizing \
        reference). The motor inertia J_a* = J_a / N_ae^2 (eq. 4) and the friction T_f* belong to the \
        dc_motor and lugre_friction blocks that close the loop: dc_motor.load_torque = load_torque + T_f*.\n\
        Events: the located zero crossing of x - gap, rising, enters in contact (logged \"in contact\"); \
        falling, it returns to disengaged. The slip direction s is a mode too: forward +1 (slip > slip_band), \
        backward -1 (slip < -slip_band), none 0 (|slip| <= slip_band: a locked clutch, whose slip is zero \
        to round-off), changed only at located zero crossings of slip -+ slip_band or, for a slip that \
        jumps at an event, by event iteration from its value; never inside a step. A located crossing \
        decides the mode at its instant even if the slip sits on the band's edge there. Without the band \
        the numerical slip of a locked clutch (round-off and solver drift, 1e-13 .. 1e-6 rad/s of either \
        sign) would flip s again and again.\n\
        Steady state (dw = 0): the actuation torque on the pressure plate T_a = N_ae (T_m - T_f*) = \
        2 rp F_n tan(alpha) - T_c (eq. 11), so the \
        actuation gain G_a = T_c / T_a = mu Rc / (2 rp tan(alpha) - mu Rc) (eq. 12; mu / (2 tan(alpha) - mu) \
        for rp = Rc, eq. 13: 1.88 at alpha = 15 deg, mu = 0.35) and the torque amplification over the \
        non-energizing actuator G_t = 2 rp tan(alpha) / (2 rp tan(alpha) - mu Rc) (eq. 16: 2.88). With \
        mu Rc >= 2 rp tan(alpha) the actuator is self-locking (load_torque <= 0 in forward slip: the clutch \
        closes itself); the block accepts it and the force then grows without bound.\n\
        The motor angle is direct feedthrough to every output; the slip only sets the mode. No states. \
        Analytic partials are supplied.",
    params: &[
        ParamSpec::optional(
            "alpha",
            ParamKind::Scalar(Some(Dim::ANGLE)),
            "15 deg",
            "rack inclination angle alpha; 0 < alpha < 90 deg (seed 003, section III-B)",
        ),
        ParamSpec::optional(
            "rp",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "0.095 m",
            "pinion position from the centre r_p (m); seed 003 table",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "Rc",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "0.095 m",
            "effective clutch friction radius R_c (m); seed 003 table",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "N_ae",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "944",
            "effective gear ratio motor / pressure plate N_ae (seed 003 table)",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "mu",
            ParamKind::Scalar(Some(Dim::DIMENSIONLESS)),
            "0.35",
            "clutch friction coefficient, nonzero (seed 003, eq. 16)",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "k_contact",
            ParamKind::Scalar(Some(Dim::STIFFNESS)),
            "5e6 N/m",
            "axial stiffness of the clutch in contact (cushion spring), dF_n/dx (N/m); \
             assumed: the seed uses a calibrated table it does not give",
        )
        .bounded(Bound::Positive),
        ParamSpec::optional(
            "gap",
            ParamKind::Scalar(Some(Dim::LENGTH)),
            "0.5 mm",
            "axial clearance from the pressure plate at theta_m = 0 to the kiss point (m); assumed",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "slip_band",
            ParamKind::Scalar(Some(Dim::ANGULAR_SPEED)),
            "1e-3 rad/s",
            "slip speeds within +-slip_band count as no slip (s = 0). Far below the slip of a \
             slipping clutch, above the slip a locked clutch shows numerically (the solver's tolerance \
             lets its two sides drift apart by about 1e-6 rad/s at rtol 1e-6)",
        )
        .bounded(Bound::NonNegative),
        ParamSpec::optional(
            "self_energizing",
            ParamKind::Bool,
            "true",
            "feed the clutch torque back into the actuator (eq. 3); false: the non-energizing reference",
        ),
    ],
    inputs: &[
        PortDecl::input("motor_angle", "actuator motor angle theta_m (rad)").unit(SignalUnit::RADIAN).feedthrough(),
        PortDecl::input("slip", "clutch slip speed, input side minus output side; only its sign is used, as a mode")
            .dim(Dim::ANGULAR_SPEED),
    ],
    outputs: &[
        PortDecl::output(
            "load_torque",
            "torque against the motor, (2 rp tan(alpha) F_n - T_c) / N_ae; to dc_motor.load_torque",
        )
        .dim(Dim::TORQUE),
        PortDecl::output("normal_force", "clutch engagement force F_n").dim(Dim::FORCE),
        PortDecl::output("clutch_torque", "clutch friction torque T_c = s mu Rc F_n, signed by the slip")
            .dim(Dim::TORQUE),
        PortDecl::output("position", "axial pressure-plate travel x = lead theta_m; the kiss point is at `gap`")
            .dim(Dim::LENGTH),
        PortDecl::output("plate_angle", "pressure-plate angle theta_a = theta_m / N_ae (rad)").unit(SignalUnit::RADIAN),
        PortDecl::output("mode", "0 disengaged, 1 in contact").unit(SignalUnit::NUMBER),
    ],
    zero_crossings: &[
        ZeroCrossingDecl {
            name: "kiss_point",
            direction: Direction::Rising,
            doc: "disengaged: the pressure plate reaches the clutch (x - gap)",
        },
        ZeroCrossingDecl {
            name: "lift_off",
            direction: Direction::Falling,
            doc: "in contact: the pressure plate leaves the clutch (x - gap)",
        },
        ZeroCrossingDecl {
            name: "slip_upper_edge",
            direction: Direction::Both,
            doc: "the slip passes the upper edge of the no-slip band (slip - slip_band)",
        },
        ZeroCrossingDecl {
            name: "slip_lower_edge",
            direction: Direction::Both,
            doc: "the slip passes the lower edge of the no-slip band (slip + slip_band)",
        },
    ],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

const IN_ANGLE: Input = Input::named(&SPEC, "motor_angle");
const IN_SLIP: Input = Input::named(&SPEC, "slip");

const Y_LOAD: Output = Output::named(&SPEC, "load_torque");
const Y_FORCE: Output = Output::named(&SPEC, "normal_force");
const Y_CLUTCH: Output = Output::named(&SPEC, "clutch_torque");
const Y_POSITION: Output = Output::named(&SPEC, "position");
const Y_PLATE_ANGLE: Output = Output::named(&SPEC, "plate_angle");
const Y_MODE: Output = Output::named(&SPEC, "mode");

const ZC_TOUCH: ZeroCrossing = ZeroCrossing::named(&SPEC, "kiss_point");
const ZC_LIFT: ZeroCrossing = ZeroCrossing::named(&SPEC, "lift_off");
const ZC_SLIP_UP: ZeroCrossing = ZeroCrossing::named(&SPEC, "slip_upper_edge");
const ZC_SLIP_DOWN: ZeroCrossing = ZeroCrossing::named(&SPEC, "slip_lower_edge");

#[derive(Clone)]
struct SelfEnergizingActuator {
    /// Axial pressure-plate travel per motor radian, 2 rp tan(alpha) / N_ae (m/rad).
    lead: f64,
    gear_ratio: f64,
    /// mu Rc: clutch torque per newton of normal force (m).
    friction_arm: f64,
    contact_stiffness: f64,
    gap: f64,
    /// Half-width of the no-slip band (rad/s).
    slip_band: f64,
    /// 1 with the clutch torque fed back into the actuator, 0 for the reference.
    feedback: f64,
    in_contact: bool,
    /// Slip direction mode: +1 forward, -1 backward, 0 none.
    slip_sign: i8,
    /// Times of the last located crossings (NaN: none): at that instant the crossing has
    /// decided the mode, and event iteration must not undo it from a value still on the root.
    contact_crossed_at: f64,
    slip_crossed_at: f64,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let alpha = ctx.scalar("alpha")?;
    if !(alpha > 0.0 && alpha < std::f64::consts::FRAC_PI_2) {
        return Err(ctx.error(
            "alpha",
            format!("the rack angle alpha = {:.6} deg must lie strictly between 0 and 90 deg", alpha.to_degrees()),
        ));
    }
    let rp = ctx.scalar("rp")?;
    let rc = ctx.scalar("Rc")?;
    let gear_ratio = ctx.scalar("N_ae")?;
    let mu = ctx.scalar("mu")?;
    if mu == 0.0 {
        let why = format!("mu = 0: block `{}` actuates a clutch without friction: no clutch torque", ctx.block_name);
        return Err(ctx.error("mu", why).with_help(
            "give the clutch's friction coefficient (seed 003: 0.35); for the non-energizing reference \
             set self_energizing = false",
        ));
    }
    Ok(Box::new(SelfEnergizingActuator {
        lead: 2.0 * rp * alpha.tan() / gear_ratio,
        gear_ratio,
        friction_arm: mu * rc,
        contact_stiffness: ctx.scalar("k_contact")?,
        gap: ctx.scalar("gap")?,
        slip_band: ctx.scalar("slip_band")?,
        feedback: if ctx.boolean("self_energizing")? { 1.0 } else { 0.0 },
        in_contact: false,
        slip_sign: 0,
        contact_crossed_at: f64::NAN,
        slip_crossed_at: f64::NAN,
    }))
}

/// Slip direction of a slip speed: +1, -1, or 0 within the band.
fn direction_of(slip: f64, band: f64) -> i8 {
    if slip > band {
        1
    } else if slip < -band {
        -1
    } else {
        0
    }
}

impl SelfEnergizingActuator {
    /// Motor-referred reaction torque per newton of normal force (m).
    fn reaction_arm(&self) -> f64 {
        self.lead - self.feedback * f64::from(self.slip_sign) * self.friction_arm / self.gear_ratio
    }

    fn set_contact(&mut self, ev: &mut EventCtx, in_contact: bool) {
        if self.in_contact != in_contact {
            self.in_contact = in_contact;
            ev.changed(if in_contact {
                "in contact: pressure plate reached the clutch (kiss point)"
            } else {
                "disengaged: pressure plate lifted off the clutch"
            });
        }
    }

    fn set_slip_sign(&mut self, ev: &mut EventCtx, slip_sign: i8) {
        if self.slip_sign != slip_sign {
            self.slip_sign = slip_sign;
            ev.changed(match slip_sign {
                1 => "slip forward: clutch torque energizes the actuator",
                -1 => "slip backward: clutch torque de-energizes the actuator",
                _ => "no slip: no clutch torque",
            });
        }
    }

    /// Bring both modes in line with the inputs now, except where a crossing located at
    /// this very instant already decided.
    fn check_modes(&mut self, ev: &mut EventCtx) {
        if ev.t != self.contact_crossed_at {
            let travel = self.lead * ev.u[IN_ANGLE] - self.gap;
            if !self.in_contact && travel > 0.0 {
                self.set_contact(ev, true);
            } else if self.in_contact && travel < 0.0 {
                self.set_contact(ev, false);
            }
        }
        if ev.t != self.slip_crossed_at {
            self.set_slip_sign(ev, direction_of(ev.u[IN_SLIP], self.slip_band));
        }
    }
}

impl Block for SelfEnergizingActuator {
    fn reads_time(&self) -> bool {
        false
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let angle = ctx.u[IN_ANGLE];
        let position = self.lead * angle;
        let force = if self.in_contact { self.contact_stiffness * (position - self.gap) } else { 0.0 };
        y[Y_LOAD] = self.reaction_arm() * force;
        y[Y_FORCE] = force;
        y[Y_CLUTCH] = f64::from(self.slip_sign) * self.friction_arm * force;
        y[Y_POSITION] = position;
        y[Y_PLATE_ANGLE] = angle / self.gear_ratio;
        y[Y_MODE] = f64::from(u8::from(self.in_contact));
    }

    fn partials(&self, _ctx: &Ctx, p: &mut Partials) -> bool {
        let m = p.n_inputs;
        let at = |y: Output| y.index() * m + IN_ANGLE.index();
        if self.in_contact {
            let dforce = self.contact_stiffness * self.lead;
            p.dy_du[at(Y_LOAD)] = self.reaction_arm() * dforce;
            p.dy_du[at(Y_FORCE)] = dforce;
            p.dy_du[at(Y_CLUTCH)] = f64::from(self.slip_sign) * self.friction_arm * dforce;
        }
        p.dy_du[at(Y_POSITION)] = self.lead;
        p.dy_du[at(Y_PLATE_ANGLE)] = 1.0 / self.gear_ratio;
        true
    }

    /// The contact functions of the other mode are held at a constant of the sign that
    /// does not trigger, so only the current mode's boundary produces events.
    fn zero_crossings(&self, ctx: &Ctx, z: &mut [f64]) {
        let travel = self.lead * ctx.u[IN_ANGLE] - self.gap;
        z[ZC_TOUCH] = if self.in_contact { -1.0 } else { travel };
        z[ZC_LIFT] = if self.in_contact { travel } else { 1.0 };
        z[ZC_SLIP_UP] = ctx.u[IN_SLIP] - self.slip_band;
        z[ZC_SLIP_DOWN] = ctx.u[IN_SLIP] + self.slip_band;
    }

    fn has_modes(&self) -> bool {
        true
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        match ev.cause {
            EventCause::ZeroCrossing { index: ZC_TOUCH, .. } if !self.in_contact => {
                self.contact_crossed_at = ev.t;
                self.set_contact(ev, true);
            }
            EventCause::ZeroCrossing { index: ZC_LIFT, .. } if self.in_contact => {
                self.contact_crossed_at = ev.t;
                self.set_contact(ev, false);
            }
            // Rising through the upper edge is forward, falling through the lower backward;
            // leaving forward (backward) through the other side of its edge is none. A slip
            // that crosses the whole band in one step crosses both edges at one instant,
            // handled in index order: up then down, so these rules leave the right mode.
            EventCause::ZeroCrossing { index: index @ (ZC_SLIP_UP | ZC_SLIP_DOWN), direction } => {
                self.slip_crossed_at = ev.t;
                let rising = direction == Direction::Rising;
                let next = match (index, rising) {
                    (ZC_SLIP_UP, true) => 1,
                    (ZC_SLIP_DOWN, false) => -1,
                    (ZC_SLIP_UP, false) if self.slip_sign == 1 => 0,
                    (ZC_SLIP_DOWN, true) if self.slip_sign == -1 => 0,
                    _ => self.slip_sign,
                };
                self.set_slip_sign(ev, next);
            }
            _ => self.check_modes(ev),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::build_block;
    use blocksim_engine::ModelErrorKind;

    const N_OUTPUTS: usize = 6;

    fn build(params: &str) -> Box<dyn Block> {
        match build_block(&TYPE, params) {
            Ok(b) => b,
            Err(e) => panic!("build failed: {}", e.message),
        }
    }

    fn outputs(b: &dyn Block, angle: f64, slip: f64) -> [f64; N_OUTPUTS] {
        let mut y = [f64::NAN; N_OUTPUTS];
        b.outputs(&Ctx { t: 0.0, x: &[], u: &[angle, slip] }, &mut y);
        y
    }

    fn event(b: &mut dyn Block, t: f64, cause: EventCause, angle: f64, slip: f64) -> Vec<String> {
        let mut msgs = Vec::new();
        let mut x: [f64; 0] = [];
        let u = [angle, slip];
        let mut ev = EventCtx::new(t, cause, &mut x, &u, &mut msgs);
        b.on_event(&mut ev);
        msgs
    }

    fn zcs(b: &dyn Block, angle: f64, slip: f64) -> [f64; 4] {
        let mut z = [f64::NAN; 4];
        b.zero_crossings(&Ctx { t: 0.0, x: &[], u: &[angle, slip] }, &mut z);
        z
    }

    /// Seed defaults: lead = 2 * 0.095 * tan(15 deg) / 944 = 5.3930e-5 m/rad.
    fn seed_lead() -> f64 {
        2.0 * 0.095 * 15f64.to_radians().tan() / 944.0
    }

    #[test]
    fn disengaged_until_the_kiss_point() {
        let mut b = build("");
        let lead = seed_lead();
        assert!((lead - 5.393_0e-5).abs() < 1e-9, "{lead}");
        let kiss = 0.5e-3 / lead; // 9.271 rad of motor travel
        event(b.as_mut(), 0.0, EventCause::ModeCheck, 0.0, 20.0);
        let y = outputs(b.as_ref(), 0.9 * kiss, 20.0);
        assert_eq!([y[Y_LOAD], y[Y_FORCE], y[Y_CLUTCH], y[Y_MODE]], [0.0; 4]);
        assert!((y[Y_POSITION] - 0.45e-3).abs() < 1e-15);
        assert!((y[Y_PLATE_ANGLE] - 0.9 * kiss / 944.0).abs() < 1e-15);
        let z = zcs(b.as_ref(), 0.9 * kiss, 20.0);
        assert!((z[ZC_TOUCH] - -0.05e-3).abs() < 1e-15 && z[ZC_LIFT] > 0.0, "{z:?}");
        assert!(z[ZC_SLIP_UP] == 20.0 - 1e-3 && z[ZC_SLIP_DOWN] == 20.0 + 1e-3, "{z:?}");
        let direction = |zc: ZeroCrossing| SPEC.zero_crossings[zc.index()].direction;
        assert_eq!(SPEC.zero_crossings.len(), 4);
        assert_eq!(direction(ZC_TOUCH), Direction::Rising);
        assert_eq!(direction(ZC_LIFT), Direction::Falling);
        assert_eq!(direction(ZC_SLIP_UP), Direction::Both);
        assert_eq!(direction(ZC_SLIP_DOWN), Direction::Both);
    }

    #[test]
    fn contact_force_and_reaction_follow_eq_3_and_8() {
        let mut b = build("");
        let lead = seed_lead();
        let kiss = 0.5e-3 / lead;
        let msgs = event(b.as_mut(), 0.0, EventCause::ModeCheck, 0.0, 20.0);
        assert_eq!(msgs, vec!["slip forward: clutch torque energizes the actuator".to_string()]);
        let msgs = event(
            b.as_mut(),
            0.2,
            EventCause::ZeroCrossing { index: ZC_TOUCH, direction: Direction::Rising },
            kiss - 1e-12,
            20.0,
        );
        assert_eq!(msgs, vec!["in contact: pressure plate reached the clutch (kiss point)".to_string()]);
        assert!(event(b.as_mut(), 0.2, EventCause::ModeCheck, kiss - 1e-12, 20.0).is_empty(), "crossing decided");
        // 0.2 mm past the kiss point: F_n = 5e6 * 0.2e-3 = 1000 N, T_c = 0.35 * 0.095 * 1000 = 33.25 N*m.
        let angle = (0.7e-3) / lead;
        let y = outputs(b.as_ref(), angle, 20.0);
        assert!((y[Y_FORCE] - 1000.0).abs() < 1e-9, "{y:?}");
        assert!((y[Y_CLUTCH] - 33.25).abs() < 1e-9);
        // load = (2 * 0.095 * tan15 * 1000 - 33.25) / 944 = (50.910 - 33.25) / 944 = 0.018708 N*m
        let expected = (2.0 * 0.095 * 15f64.to_radians().tan() * 1000.0 - 33.25) / 944.0;
        assert!((y[Y_LOAD] - expected).abs() < 1e-12, "{} vs {expected}", y[Y_LOAD]);
        assert!((y[Y_LOAD] - 0.018_708).abs() < 1e-6);
        assert_eq!(y[Y_MODE], 1.0);
        // Actuation gain at this static point: G_a = T_c / (N_ae load) = mu / (2 tan(alpha) - mu) (eq. 13).
        let g_a = y[Y_CLUTCH] / (944.0 * y[Y_LOAD]);
        let eq13 = 0.35 / (2.0 * 15f64.to_radians().tan() - 0.35);
        assert!((g_a - eq13).abs() < 1e-12 && (eq13 - 1.8828).abs() < 1e-4, "G_a {g_a} vs {eq13}");
        // The pressure plate leaving the clutch is watched now, not the arrival.
        let z = zcs(b.as_ref(), angle, 20.0);
        assert!(z[ZC_TOUCH] < 0.0 && (z[ZC_LIFT] - 0.2e-3).abs() < 1e-15, "{z:?}");
        let msgs = event(
            b.as_mut(),
            0.5,
            EventCause::ZeroCrossing { index: ZC_LIFT, direction: Direction::Falling },
            kiss,
            20.0,
        );
        assert_eq!(msgs, vec!["disengaged: pressure plate lifted off the clutch".to_string()]);
        assert_eq!(outputs(b.as_ref(), 1.1 * kiss, 20.0)[Y_FORCE], 0.0, "mode decides, not the angle");
    }

    #[test]
    fn torque_amplification_matches_eq_16() {
        // Same motor torque on both: F_n = N_ae T_m / reaction_arm; the ratio is G_t.
        let mut energizing = build("");
        let mut reference = build("self_energizing = false");
        let angle = 0.8e-3 / seed_lead();
        for b in [&mut energizing, &mut reference] {
            event(b.as_mut(), 0.0, EventCause::ModeCheck, angle, 5.0);
        }
        let (ye, yr) = (outputs(energizing.as_ref(), angle, 5.0), outputs(reference.as_ref(), angle, 5.0));
        assert_eq!(ye[Y_FORCE], yr[Y_FORCE]);
        assert_eq!(ye[Y_CLUTCH], yr[Y_CLUTCH], "the reference still transmits T_c");
        let g_t = (ye[Y_FORCE] / ye[Y_LOAD]) / (yr[Y_FORCE] / yr[Y_LOAD]);
        let t = 2.0 * 0.095 * 15f64.to_radians().tan();
        let eq16 = t / (t - 0.35 * 0.095);
        assert!((g_t - eq16).abs() < 1e-12, "{g_t} vs {eq16}");
        assert!((eq16 - 2.8827).abs() < 1e-4, "{eq16}");
    }

    #[test]
    fn slip_direction_is_a_mode() {
        let mut b = build("");
        let angle = 0.7e-3 / seed_lead();
        event(b.as_mut(), 0.0, EventCause::ModeCheck, angle, 3.0);
        let forward = outputs(b.as_ref(), angle, 3.0);
        assert_eq!(outputs(b.as_ref(), angle, -3.0), forward, "the slip value inside a step does not matter");
        let msgs = event(
            b.as_mut(),
            1.0,
            EventCause::ZeroCrossing { index: ZC_SLIP_UP, direction: Direction::Falling },
            angle,
            1e-3,
        );
        assert_eq!(msgs, vec!["no slip: no clutch torque".to_string()]);
        let msgs = event(
            b.as_mut(),
            1.0,
            EventCause::ZeroCrossing { index: ZC_SLIP_DOWN, direction: Direction::Falling },
            angle,
            -1e-3,
        );
        assert_eq!(msgs, vec!["slip backward: clutch torque de-energizes the actuator".to_string()]);
        assert!(event(b.as_mut(), 1.0, EventCause::ModeCheck, angle, -1e-3).is_empty(), "crossing decided");
        let backward = outputs(b.as_ref(), angle, -3.0);
        assert!((backward[Y_CLUTCH] + forward[Y_CLUTCH]).abs() < 1e-12);
        // De-energizing: the reaction grows by 2 T_c / N_ae.
        assert!((backward[Y_LOAD] - forward[Y_LOAD] - 2.0 * forward[Y_CLUTCH] / 944.0).abs() < 1e-12);
        let msgs = event(b.as_mut(), 2.0, EventCause::ModeCheck, angle, 0.0);
        assert_eq!(msgs, vec!["no slip: no clutch torque".to_string()]);
        let y = outputs(b.as_ref(), angle, 0.0);
        assert_eq!(y[Y_CLUTCH], 0.0);
        assert!((y[Y_LOAD] - seed_lead() * y[Y_FORCE]).abs() < 1e-15);
    }

    #[test]
    fn a_locked_clutch_round_off_slip_is_no_slip() {
        let mut b = build("");
        let angle = 0.7e-3 / seed_lead();
        event(b.as_mut(), 0.0, EventCause::ModeCheck, angle, 5.0);
        let msgs = event(b.as_mut(), 1.0, EventCause::ModeCheck, angle, 0.0);
        assert_eq!(msgs, vec!["no slip: no clutch torque".to_string()], "locked: slip zero");
        for slip in [1e-13, -1e-13, 2e-6, -2e-6, 9e-4, -9e-4] {
            let z = zcs(b.as_ref(), angle, slip);
            assert!(z[ZC_SLIP_UP] < 0.0 && z[ZC_SLIP_DOWN] > 0.0, "slip {slip}: no crossing inside the band");
            assert!(event(b.as_mut(), 1.0, EventCause::ModeCheck, angle, slip).is_empty(), "slip {slip}");
        }
        // A slip that jumps across the whole band in one step crosses both edges at one
        // instant, handled in index order (up, then down): the mode ends forward.
        event(b.as_mut(), 2.0, EventCause::ModeCheck, angle, -1.0);
        let rising = |index| EventCause::ZeroCrossing { index, direction: Direction::Rising };
        event(b.as_mut(), 3.0, rising(ZC_SLIP_UP), angle, 1.0);
        event(b.as_mut(), 3.0, rising(ZC_SLIP_DOWN), angle, 1.0);
        assert!(outputs(b.as_ref(), angle, 1.0)[Y_CLUTCH] > 0.0, "forward after crossing the band upwards");
    }

    #[test]
    fn partials_match_finite_differences() {
        let mut b = build("mu = 0.3\nk_contact = \"2e6 N/m\"");
        let angle = 12.0;
        event(b.as_mut(), 0.0, EventCause::ModeCheck, angle, -1.0);
        let mut p = Partials::new(0, 2, N_OUTPUTS);
        assert!(b.partials(&Ctx { t: 0.0, x: &[], u: &[angle, -1.0] }, &mut p));
        let (y0, y1) = (outputs(b.as_ref(), angle, -1.0), outputs(b.as_ref(), angle + 1e-6, -1.0));
        for o in 0..N_OUTPUTS {
            let fd = (y1[o] - y0[o]) / 1e-6;
            let (angle_col, slip_col) = (o * 2 + IN_ANGLE.index(), o * 2 + IN_SLIP.index());
            assert!(
                (p.dy_du[angle_col] - fd).abs() <= 1e-6 * fd.abs().max(1e-3),
                "output {o}: {} vs {fd}",
                p.dy_du[angle_col]
            );
            assert_eq!(p.dy_du[slip_col], 0.0);
        }
        assert!(p.dy_du[Y_FORCE.index() * 2 + IN_ANGLE.index()] > 0.0);
        let ports = b.ports(&SPEC);
        assert!(ports.inputs[IN_ANGLE.index()].feedthrough && !ports.inputs[IN_SLIP.index()].feedthrough);
    }

    #[test]
    fn rejects_non_physical_geometry() {
        for (params, name) in [
            ("alpha = \"90 deg\"", "alpha"),
            ("alpha = 0", "alpha"),
            ("rp = 0", "rp"),
            ("N_ae = -3", "N_ae"),
            ("mu = -0.1", "mu"),
            ("k_contact = \"inf\"", "k_contact"),
            ("gap = \"-1 mm\"", "gap"),
            ("slip_band = \"-1 rad/s\"", "slip_band"),
        ] {
            let Err(e) = build_block(&TYPE, params) else { panic!("accepted {params}") };
            assert_eq!(e.kind, ModelErrorKind::BadValue, "{params}");
            assert!(e.message.contains(name), "{params}: {}", e.message);
        }
        let Err(e) = build_block(&TYPE, "self_energizing = 1") else { panic!("accepted 1 for a bool") };
        assert_eq!(e.kind, ModelErrorKind::BadValue);
        let Err(e) = build_block(&TYPE, "self_energizing = \"0.5\"") else { panic!("accepted 0.5 for a bool") };
        assert!(e.message.contains("neither 1 (true) nor 0 (false)"), "{}", e.message);
    }

    #[test]
    fn the_feedback_switch_takes_an_expression() {
        // A [parameters] flag reaches the bool through an expression: 1 true, 0 false.
        let angle = 0.7e-3 / seed_lead();
        let load = |params: &str| {
            let mut b = build(params);
            event(b.as_mut(), 0.0, EventCause::ModeCheck, angle, 3.0);
            outputs(b.as_ref(), angle, 3.0)[Y_LOAD]
        };
        assert_eq!(load("self_energizing = \"2 - 1\""), load("self_energizing = true"));
        assert_eq!(load("self_energizing = \"1 > 2\""), load("self_energizing = false"));
        assert!(load("self_energizing = true") < load("self_energizing = false"), "energizing lowers the load");
    }
}
