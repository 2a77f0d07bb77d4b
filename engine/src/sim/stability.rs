//! Watching an explicit fixed-step run for a step beyond the method's stability limit.
//!
//! Euler at 1 ms on amt4 integrates hydraulic modes of some -1e6 1/s: each step
//! multiplies them by about a thousand, and the run ends with pressures of -2e8 bar and
//! exit code 0. A variable-step explicit method shortens its steps instead (slow, but
//! right), and implicit methods are stable there, so only explicit fixed steps are
//! watched: at the start and every [`defaults::STABILITY_CHECK_STEPS`] steps the
//! Jacobian's eigenvalues are checked against the method's stability function
//! (`blocksim_solvers::stability`), and the first mode found growing is a warning naming
//! the states it lives in.

use blocksim_solvers::{unstable_mode, Method, UnstableMode};

use super::schedule::seconds_text;
use crate::compile::System;
use crate::defaults;
use crate::Warning;

pub struct StabilityWatch {
    method: Method,
    /// The longest step the solver takes: its fixed step, or a shorter sample period.
    step_s: f64,
    rtol: f64,
    atol: f64,
    next_check_step: u64,
    /// One warning says it; the run is not checked again after it.
    reported: bool,
}

impl StabilityWatch {
    /// A watch for `method` stepping at most `step_s`; `None` if the method is implicit
    /// or variable-step, which need none.
    pub fn new(method: Method, step_s: Option<f64>, tolerances: (f64, f64)) -> Option<StabilityWatch> {
        let step_s = step_s.filter(|_| method.is_fixed_step() && !method.is_implicit())?;
        let (rtol, atol) = tolerances;
        Some(StabilityWatch { method, step_s, rtol, atol, next_check_step: 0, reported: false })
    }

    /// Check at (t, x) if it is time to (step `steps` of the run). A model whose Jacobian
    /// cannot be evaluated here is left to the run's own error reporting.
    pub fn check(&mut self, sys: &mut System, t: f64, x: &[f64], steps: u64) -> Option<Warning> {
        if self.reported || steps < self.next_check_step {
            return None;
        }
        self.next_check_step = steps + defaults::STABILITY_CHECK_STEPS;
        let mode = unstable_mode(self.method, sys, t, x, self.step_s, self.atol).ok()??;
        self.reported = true;
        Some(self.warning(sys, t, x, &mode))
    }

    fn warning(&self, sys: &System, t: f64, x: &[f64], mode: &UnstableMode) -> Warning {
        // The eigenvector in units of each state's tolerance, as the error control would
        // see it: a pressure in Pa must not outweigh a position in m by its unit alone.
        let mut weights: Vec<(f64, usize)> = mode
            .shape
            .iter()
            .enumerate()
            .map(|(i, m)| (m / (self.atol + self.rtol * x[i].abs()), i))
            .filter(|(w, _)| *w > 0.0)
            .collect();
        weights.sort_by(|a, b| b.0.total_cmp(&a.0));
        let largest = weights.first().map_or(0.0, |w| w.0);
        let owners: Vec<(&str, &str)> = weights
            .iter()
            .take_while(|(w, _)| *w >= defaults::STABILITY_MODE_SHARE * largest)
            .take(3)
            .filter_map(|&(_, i)| sys.state_owner(i))
            .collect();
        let states: Vec<String> = owners.iter().map(|(block, state)| format!("{block}.{state}")).collect();
        let mut blocks: Vec<String> = Vec::new();
        for (block, _) in &owners {
            if !blocks.iter().any(|b| b == block) {
                blocks.push(block.to_string());
            }
        }
        let lambda = mode.eigenvalue;
        let eigenvalue = if lambda.im.abs() > 1e-9 * lambda.norm() {
            format!("{:.3e} {} {:.3e}i 1/s", lambda.re, if lambda.im < 0.0 { '-' } else { '+' }, lambda.im.abs())
        } else {
            format!("{:.3e} 1/s", lambda.re)
        };
        let message = format!(
            "at t = {t} s the {} step of {} is beyond the method's stability limit: the model damps a mode \
             (eigenvalue {eigenvalue}, in {}) that each step multiplies by {:.3e} instead{}, so the results \
             from about here on are numerical noise; all stay bounded for steps up to {}",
            self.method.name(),
            seconds_text(self.step_s),
            if states.is_empty() { "unnamed states".to_string() } else { states.join(", ") },
            mode.amplification,
            match mode.growing_modes {
                1 => String::new(),
                n => format!(" (and {} more damped modes grow)", n - 1),
            },
            seconds_text(mode.stable_step_s),
        );
        Warning::new(blocks, message).with_help(format!(
            "use an implicit solver (--solver ode14x, radau5 or bdf) or a step below {}",
            seconds_text(mode.stable_step_s)
        ))
    }
}
