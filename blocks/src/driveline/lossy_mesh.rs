//! The modes of a lossy tooth mesh, shared by `gear`, `final_drive` and the planetary
//! sets: Modelica's LossyGear (Pelchen 2002) without bearing friction.
//!
//! A mesh passes the torque `lambda` its driving member gives it on with the factor
//! `eta_f` while power flows forward (driving member to driven) and `1 / eta_b` while it
//! flows back. It rolls forward or backward (the sign of the driving member's speed
//! `w`, relative to the carrier in a planetary set) or is stuck: then a second row holds
//! `w = 0`, and the tooth friction `tau_s` (that row's torque) must stay in the band the
//! rolling modes' losses span,
//!
//! ```text
//! (1 - 1/eta_b) lambda <= tau_s <= (1 - eta_f) lambda    (lambda >= 0)
//! (1 - eta_f) lambda   <= tau_s <= (1 - 1/eta_b) lambda  (lambda < 0)
//! ```
//!
//! with `lambda` = mesh torque + `tau_s`. The block owns the rows and reads their torques;
//! this holds the mode and decides it: zero crossings of the power flow (lambda's sign
//! while rolling), of the speed (rolling to stuck) and of the band's two edges (stuck to
//! rolling), and the consistent mode at any other event.

use std::borrow::Cow;

use blocksim_engine::ports::ZeroCrossing;
use blocksim_engine::{BuildCtx, Direction, EventCause, EventCtx, ModelError};

/// A mesh's zero-crossing functions, their names and watched directions, from its first
/// function on (a block with several meshes has them one after the other).
pub(crate) const CROSSINGS: [(&str, Direction); 4] = [
    ("power_flow", Direction::Falling),
    ("standstill", Direction::Falling),
    ("breakaway_forward", Direction::Falling),
    ("breakaway_backward", Direction::Falling),
];
const ZC_POWER_FLOW: usize = 0;
const ZC_STANDSTILL: usize = 1;
const ZC_BREAKAWAY_FORWARD: usize = 2;
const ZC_BREAKAWAY_BACKWARD: usize = 3;

/// Speeds this small, relative to the members' speeds, count as standing still when the
/// mode is chosen at an event that is not the mesh's own standstill crossing.
const STANDSTILL_TOLERANCE: f64 = 1e-12;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// Turning with `w` of sign `direction` (+1 or -1), power flowing from the driving
    /// member to the driven one if `forward`.
    Rolling { direction: f64, forward: bool },
    /// Held by the tooth friction: `w = 0`.
    Stuck,
}

/// What the mesh sees at one evaluation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MeshState {
    /// The driving member's speed (relative to the carrier in a planetary set), rad/s.
    pub speed: f64,
    /// A speed of the members the standstill tolerance is relative to, rad/s.
    pub speed_scale: f64,
    /// The mesh row's torque (the network's constraint torque), N m.
    pub mesh_torque: f64,
    /// The stuck row's torque, N m (read only while stuck).
    pub stuck_torque: f64,
}

/// The band the stuck mesh's friction must stay in.
#[derive(Debug, Clone, Copy)]
struct StuckBand {
    /// Above it the mesh rolls forward (w > 0).
    upper: f64,
    /// Below it, backward.
    lower: f64,
}

#[derive(Debug, Clone)]
pub(crate) struct LossyMesh {
    efficiency_forward: f64,
    efficiency_backward: f64,
    mode: Mode,
    /// When it last broke away: at that instant it stands still but must not stick again.
    released_at: f64,
    /// Its first zero-crossing function among its block's.
    first_crossing: usize,
}

fn sign_of(v: f64) -> f64 {
    if v < 0.0 {
        -1.0
    } else {
        1.0
    }
}

impl LossyMesh {
    /// A mesh with the efficiencies of its block's parameters `[forward, backward]`
    /// (backward omitted: the forward one), its zero-crossing functions starting at the
    /// block's `first_crossing`.
    pub fn read(
        ctx: &BuildCtx,
        [forward, backward]: [&str; 2],
        first_crossing: ZeroCrossing,
    ) -> Result<Self, ModelError> {
        let efficiency = ctx.scalar(forward)?;
        let efficiency_backward = ctx.optional_scalar(backward)?.unwrap_or(efficiency);
        Ok(LossyMesh::new(efficiency, efficiency_backward, first_crossing))
    }

    /// A mesh of these efficiencies whose zero-crossing functions start at its block's
    /// `first_crossing`.
    pub fn new(efficiency_forward: f64, efficiency_backward: f64, first_crossing: ZeroCrossing) -> Self {
        LossyMesh {
            efficiency_forward,
            efficiency_backward,
            mode: Mode::Rolling { direction: 1.0, forward: true },
            released_at: f64::NAN,
            first_crossing: first_crossing.index(),
        }
    }

    /// How many zero-crossing functions it has: an ideal mesh none (a block's spec does
    /// not declare them for that reason; the block answers from here).
    pub fn num_crossings(&self) -> usize {
        if self.lossy() {
            CROSSINGS.len()
        } else {
            0
        }
    }

    /// The watched direction of its block's crossing `index` (one of its meshes').
    pub fn crossing_direction(index: usize) -> Direction {
        CROSSINGS[index % CROSSINGS.len()].1
    }

    /// Whether it loses anything: an ideal mesh has no modes and never sticks.
    pub fn lossy(&self) -> bool {
        self.efficiency_forward < 1.0 || self.efficiency_backward < 1.0
    }

    pub fn stuck(&self) -> bool {
        self.mode == Mode::Stuck
    }

    /// The efficiency factor of the mesh row: eta_f forward, 1/eta_b backward, 1 stuck
    /// (the tooth friction is then the stuck row's torque).
    pub fn factor(&self) -> f64 {
        match self.mode {
            Mode::Rolling { forward: true, .. } => self.efficiency_forward,
            Mode::Rolling { forward: false, .. } => 1.0 / self.efficiency_backward,
            Mode::Stuck => 1.0,
        }
    }

    /// The stuck row's torque while stuck, else 0.
    pub fn friction(&self, s: &MeshState) -> f64 {
        if self.stuck() {
            s.stuck_torque
        } else {
            0.0
        }
    }

    /// The torque the driving member gives the mesh: the mesh row's plus, stuck, the
    /// friction's.
    pub fn lambda(&self, s: &MeshState) -> f64 {
        s.mesh_torque + self.friction(s)
    }

    /// The power the mesh dissipates, (1 - f) times the mesh row's power.
    pub fn power_loss(&self, s: &MeshState) -> f64 {
        (1.0 - self.factor()) * s.mesh_torque * s.speed
    }

    /// +1 rolling forward, 0 stuck, -1 rolling backward (Modelica's `mode`); an ideal
    /// mesh: the sign of its speed.
    pub fn mode_value(&self, s: &MeshState) -> f64 {
        match self.mode {
            _ if !self.lossy() => sign_of(s.speed),
            Mode::Rolling { direction, .. } => direction,
            Mode::Stuck => 0.0,
        }
    }

    pub fn mode_name(&self) -> Option<Cow<'_, str>> {
        self.lossy().then(|| mode_text(self.mode).into())
    }

    /// Its mode's place in [`MODE_TEXTS`]: 0 for an ideal mesh.
    pub fn mode_number(&self) -> usize {
        if self.lossy() {
            mode_number(self.mode)
        } else {
            0
        }
    }

    fn band(&self, lambda: f64) -> StuckBand {
        let forward_loss = (1.0 - self.efficiency_forward) * lambda;
        let backward_loss = (1.0 - 1.0 / self.efficiency_backward) * lambda;
        if lambda >= 0.0 {
            StuckBand { upper: forward_loss, lower: backward_loss }
        } else {
            StuckBand { upper: backward_loss, lower: forward_loss }
        }
    }

    /// Each function is positive while its mode holds and falls through zero when it
    /// ends (a direction is fixed per function, so the signs follow the mode); those of
    /// the other modes are held at 1.
    pub fn zero_crossings(&self, s: &MeshState, z: &mut [f64]) {
        let z = &mut z[self.first_crossing..self.first_crossing + CROSSINGS.len()];
        z.fill(1.0);
        // An ideal mesh beside a lossy one (a Ravigneaux set's other train) has no modes.
        if !self.lossy() {
            return;
        }
        let lambda = self.lambda(s);
        match self.mode {
            Mode::Rolling { direction, forward } => {
                // The power lambda w keeps its sign while lambda does (w keeps `direction`).
                z[ZC_POWER_FLOW] = if forward { lambda * direction } else { -lambda * direction };
                z[ZC_STANDSTILL] = direction * s.speed;
            }
            Mode::Stuck => {
                let band = self.band(lambda);
                z[ZC_BREAKAWAY_FORWARD] = band.upper - s.stuck_torque;
                z[ZC_BREAKAWAY_BACKWARD] = s.stuck_torque - band.lower;
            }
        }
    }

    /// The mode its inputs call for, at an instant that is not a located crossing of its own.
    fn consistent_mode(&self, t: f64, s: &MeshState) -> Mode {
        let lambda = self.lambda(s);
        let standing = s.speed.abs() <= STANDSTILL_TOLERANCE * (1.0 + s.speed.abs() + s.speed_scale.abs());
        match self.mode {
            Mode::Rolling { .. } if standing && self.released_at != t => Mode::Stuck,
            Mode::Rolling { direction, forward } => {
                let power = lambda * s.speed;
                // Keep the flow where the power is (about) zero: both factors then agree.
                if power.abs() <= f64::EPSILON * (1.0 + lambda.abs()) {
                    Mode::Rolling { direction, forward }
                } else {
                    Mode::Rolling { direction: sign_of(s.speed), forward: power > 0.0 }
                }
            }
            Mode::Stuck => {
                let band = self.band(lambda);
                if s.stuck_torque > band.upper {
                    rolling(1.0, lambda)
                } else if s.stuck_torque < band.lower {
                    rolling(-1.0, lambda)
                } else {
                    Mode::Stuck
                }
            }
        }
    }

    /// Handle any event of its block: its own crossings, and a consistent mode at any
    /// other; reports a change through `ev`.
    pub fn on_event(&mut self, ev: &mut EventCtx, s: &MeshState) {
        if !self.lossy() {
            return;
        }
        let lambda = self.lambda(s);
        let own = match ev.cause {
            EventCause::ZeroCrossing { index, .. } => index.index().checked_sub(self.first_crossing),
            _ => None,
        };
        let next = match (own, self.mode) {
            (Some(ZC_POWER_FLOW), Mode::Rolling { direction, forward }) => {
                Mode::Rolling { direction, forward: !forward }
            }
            (Some(ZC_STANDSTILL), Mode::Rolling { .. }) => Mode::Stuck,
            (Some(ZC_BREAKAWAY_FORWARD), Mode::Stuck) => rolling(1.0, lambda),
            (Some(ZC_BREAKAWAY_BACKWARD), Mode::Stuck) => rolling(-1.0, lambda),
            _ => self.consistent_mode(ev.t, s),
        };
        if next == self.mode {
            return;
        }
        let message = match (self.mode, next) {
            (Mode::Stuck, _) => {
                let band = self.band(lambda);
                format!(
                    "breakaway, {}: tooth friction {:.6} N m outside [{:.6}, {:.6}] N m",
                    mode_text(next),
                    s.stuck_torque,
                    band.lower,
                    band.upper
                )
            }
            (_, Mode::Stuck) => format!("stuck (w {:.3e} rad/s)", s.speed),
            _ => mode_text(next).to_string(),
        };
        if self.mode == Mode::Stuck {
            self.released_at = ev.t;
        }
        self.mode = next;
        ev.changed(message);
    }
}

/// Rolling in `direction` with the power flow the torque gives: forward if lambda turns
/// the same way; at lambda = 0 the other member drives: backward.
fn rolling(direction: f64, lambda: f64) -> Mode {
    Mode::Rolling { direction, forward: lambda * direction > 0.0 }
}

fn mode_text(mode: Mode) -> &'static str {
    MODE_TEXTS[mode_number(mode)]
}

/// A mode's place in [`MODE_TEXTS`] (an ideal mesh's, 0, is not among them).
fn mode_number(mode: Mode) -> usize {
    match mode {
        Mode::Rolling { direction, forward: true } if direction > 0.0 => 1,
        Mode::Rolling { forward: true, .. } => 2,
        Mode::Rolling { direction, .. } if direction > 0.0 => 3,
        Mode::Rolling { .. } => 4,
        Mode::Stuck => 5,
    }
}

/// What a mesh's modes are called, by [`LossyMesh::mode_number`]: an ideal mesh (no
/// modes) first, for blocks that name the modes of several meshes together.
pub(crate) const MODE_TEXTS: [&str; 6] = [
    "ideal",
    "rolling forward, power a -> b",
    "rolling backward, power a -> b",
    "rolling forward, power b -> a",
    "rolling backward, power b -> a",
    "stuck",
];
