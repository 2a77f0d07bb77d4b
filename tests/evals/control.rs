//! Evaluations of the control blocks against analytic and published references.

use super::common::{run_ok, run_with_solver, Outcome};
use blocksim_engine::EventRecord;

/// Events of one block, in order.
fn events_of<'a>(events: &'a [EventRecord], block: &str) -> Vec<&'a EventRecord> {
    events.iter().filter(|e| e.block == block).collect()
}

#[test]
fn pi_on_a_first_order_plant_matches_the_closed_loop_solution() {
    let out = run_ok("models/control/pid_first_order.toml");
    let (k, tau, kp, ki): (f64, f64, f64, f64) = (2.0, 0.5, 1.5, 8.0);
    // e = y - 1 obeys e'' + 2 sigma e' + wn^2 e = 0, e(0) = -1, e'(0) = K Kp / tau.
    let sigma = (1.0 + k * kp) / (2.0 * tau);
    let wd = (k * ki / tau - sigma * sigma).sqrt();
    let (e0, de0) = (-1.0, k * kp / tau);
    let exact_e = |t: f64| (-sigma * t).exp() * (e0 * (wd * t).cos() + (de0 + sigma * e0) / wd * (wd * t).sin());
    let y = out.series("plant.out");
    let u = out.series("controller.out");
    let (mut worst_y, mut worst_u): (f64, f64) = (0.0, 0.0);
    for (i, &t) in out.memory.times.iter().enumerate() {
        let ye = 1.0 + exact_e(t);
        // Steady state u = 1/K; from the plant equation, u = (tau y' + y)/K.
        let de =
            (-sigma * t).exp() * ((de0 + sigma * e0) * (wd * t).cos() - e0 * wd * (wd * t).sin()) - sigma * exact_e(t);
        let ue = (tau * de + ye) / k;
        worst_y = worst_y.max((y[i] - ye).abs());
        worst_u = worst_u.max((u[i] - ue).abs());
    }
    println!("pid_first_order: max |y - y_exact| = {worst_y:.3e}, max |u - u_exact| = {worst_u:.3e}");
    assert_eq!(out.memory.times.len(), 201);
    assert!(worst_y < 1e-8, "plant output error {worst_y:e}");
    assert!(worst_u < 1e-7, "controller output error {worst_u:e}");
}

#[test]
fn discrete_pid_matches_its_difference_equations() {
    let out = run_ok("models/control/pid_discrete.toml");
    let (ts, k, tau) = (1e-3, 2.0, 0.05);
    let (kp, ki, kd, tf, b, c, limit, tt) = (1.2, 40.0, 0.004, 0.005, 0.9, 0.5, 1.2, 0.02);
    let a = f64::exp(-ts / tau);
    let (mut y, mut integral, mut derivative, mut previous_ed) = (0.0, 0.0, 0.0, 0.0);
    let plant = out.series("plant.out");
    let control = out.series("controller.out");
    assert_eq!(out.memory.times.len(), 301, "one row per sample");
    let (mut worst_y, mut worst_u, mut saturated): (f64, f64, usize) = (0.0, 0.0, 0);
    for (i, &t) in out.memory.times.iter().enumerate() {
        assert!((t - i as f64 * ts).abs() < 1e-12);
        let r = 1.0;
        let ed = c * r - y;
        derivative = (tf * derivative + kd * (ed - previous_ed)) / (tf + ts);
        previous_ed = ed;
        let v = kp * (b * r - y) + integral + derivative;
        let u = v.clamp(-limit, limit);
        saturated += usize::from(u != v);
        worst_y = worst_y.max((plant[i] - y).abs());
        worst_u = worst_u.max((control[i] - u).abs());
        integral += ts * (ki * (r - y) + (u - v) / tt);
        y = a * y + k * (1.0 - a) * u;
    }
    println!(
        "pid_discrete: max |y - y_k| = {worst_y:.3e}, max |u - u_k| = {worst_u:.3e}, {saturated} samples at the limit"
    );
    assert!(saturated > 0, "the test must exercise the limit and the back-calculation");
    assert!(worst_y < 1e-9, "plant output error {worst_y:e}");
    assert!(worst_u < 1e-9, "controller output error {worst_u:e}");
}

/// Gear changes of the schedule in gearshift_logic: at v = 2 t = 6, 12, 18 m/s.
const SHIFT_TIMES: [f64; 3] = [3.0, 6.0, 9.0];
const BOUNDARIES: [f64; 3] = [0.2, 0.4, 1.1];

#[test]
fn phase_scheduler_switches_exactly_after_each_request() {
    let out = run_ok("models/control/gearshift_logic.toml");
    let events = &out.result.events;
    let shifts = events_of(events, "schedule");
    assert_eq!(shifts.len(), 3, "{shifts:?}");
    for (e, t) in shifts.iter().zip(SHIFT_TIMES) {
        assert!((e.t - t).abs() < 1e-9, "shift at {} vs {t}", e.t);
    }
    let phases = events_of(events, "phases");
    assert_eq!(phases.len(), 12, "{phases:?}");
    let mut worst: f64 = 0.0;
    for (n, shift) in shifts.iter().enumerate() {
        let seq = &phases[4 * n..4 * n + 4];
        assert_eq!(seq[0].message, "triggered: phase 1");
        assert_eq!(seq[0].t, shift.t, "the request starts the timer at the shift instant");
        for (k, (e, b)) in seq[1..].iter().zip(BOUNDARIES).enumerate() {
            assert_eq!(e.message, format!("phase {}", k + 2));
            worst = worst.max((e.t - (shift.t + b)).abs());
        }
    }
    println!("phase_scheduler: max |t_event - (t_s + b)| = {worst:.3e} s");
    assert!(worst <= 1e-12, "phase switching off by {worst:e} s");
    // The phase output on the recorded grid: 4 (engaged) between sequences, 2 at t_s + 0.3.
    let phase = out.series("phases.phase");
    let at = |t: f64| out.memory.times.iter().position(|&x| (x - t).abs() < 1e-9).map(|i| phase[i]);
    assert_eq!(at(3.3), Some(2.0));
    assert_eq!(at(5.0), Some(4.0));
    assert_eq!(at(1.0), Some(0.0), "idle before the first request");
}

#[test]
fn state_machine_transitions_at_the_located_times() {
    let out = run_ok("models/control/gearshift_logic.toml");
    let events = &out.result.events;
    let shifts = events_of(events, "schedule");
    let transitions = events_of(events, "shift_logic");
    assert_eq!(transitions.len(), 12, "{transitions:?}");
    let names = ["engaged -> opening", "opening -> synchronising", "synchronising -> closing", "closing -> engaged"];
    let mut worst: f64 = 0.0;
    for (n, shift) in shifts.iter().enumerate() {
        let seq = &transitions[4 * n..4 * n + 4];
        for (k, e) in seq.iter().enumerate() {
            assert!(e.message.starts_with(names[k]), "{}", e.message);
            let due = if k == 0 { shift.t } else { shift.t + BOUNDARIES[k - 1] };
            worst = worst.max((e.t - due).abs());
        }
    }
    println!("state_machine: max |t_transition - t_due| = {worst:.3e} s");
    assert!(worst < 1e-9, "transitions off by {worst:e} s");
    // The clutch command of the machine: 1 engaged, ramps down in opening, up in closing.
    let clutch = out.series("shift_logic.clutch");
    let at = |t: f64| out.memory.times.iter().position(|&x| (x - t).abs() < 1e-9).map(|i| clutch[i]);
    assert_eq!(at(2.0), Some(1.0));
    assert!(at(3.1).is_some_and(|c| (c - 0.5).abs() < 1e-6), "{:?}", at(3.1));
    assert!(at(3.75).is_some_and(|c| (c - 0.5).abs() < 1e-6), "{:?}", at(3.75));
}

#[test]
fn shift_schedule_hysteresis_times() {
    let out = run_ok("models/control/shift_hysteresis.toml");
    let shifts = events_of(&out.result.events, "schedule");
    let w = 2.0 * std::f64::consts::PI * 0.1;
    let pi = std::f64::consts::PI;
    // v = 10 + 8 sin(w t): up 2 -> 3 at 15 m/s, down 3 -> 2 at 13, down 2 -> 1 at 7, up 1 -> 2 at 9.
    let mut expected = vec![(0.0, "gear 1 -> 2")];
    for n in 0..2 {
        let t0 = n as f64 * 10.0;
        expected.push((t0 + (0.625f64).asin() / w, "gear 2 -> 3"));
        expected.push((t0 + (pi - (0.375f64).asin()) / w, "gear 3 -> 2"));
        expected.push((t0 + (pi + (0.375f64).asin()) / w, "gear 2 -> 1"));
        expected.push((t0 + (2.0 * pi - (0.125f64).asin()) / w, "gear 1 -> 2"));
    }
    assert_eq!(shifts.len(), expected.len(), "{shifts:?}");
    let mut worst: f64 = 0.0;
    for (e, (t, what)) in shifts.iter().zip(&expected) {
        assert!(e.message.starts_with(what), "{} at {}, expected {what} at {t}", e.message, e.t);
        worst = worst.max((e.t - t).abs());
    }
    println!("shift_schedule: max |t_shift - t_exact| = {worst:.3e} s over {} shifts", shifts.len());
    assert!(worst < 1e-8, "shift times off by {worst:e} s");
    // Between the lines the gear depends on the way the speed came: at v = 10 m/s (t = 0, 5, 10)
    // the schedule is in 2nd both times, at 11 m/s rising it is 2nd, falling (from 18) 2nd too,
    // but at 14 m/s rising it is 2nd and falling it is 3rd.
    let gear = out.series("schedule.gear");
    let v = out.series("speed.out");
    let (mut rising_14, mut falling_14) = (None, None);
    for i in 1..v.len() {
        if (v[i] - 14.0).abs() < 0.3 {
            if v[i] > v[i - 1] {
                rising_14.get_or_insert(gear[i]);
            } else {
                falling_14.get_or_insert(gear[i]);
            }
        }
    }
    assert_eq!((rising_14, falling_14), (Some(2.0), Some(3.0)));
}

#[test]
fn driver_follows_a_us06_segment() {
    let out = run_ok("models/control/driver_us06.toml");
    check_driver_follows_us06(&out, "dopri5");
    // Under bdf the vehicle's lower limit (v = 0 at a stop) once made Newton's corrections
    // alternate at round-off, 1e-30 on a state of 0.16, and the run failed at t = 44 s.
    let bdf = run_with_solver("models/control/driver_us06.toml", "bdf", None, 1e-8, 1e-10);
    check_driver_follows_us06(&bdf, "bdf");
    let (v, v_bdf) = (out.series("vehicle.out"), bdf.series("vehicle.out"));
    // Compared on the rows both have: the output grid (event rows differ between solvers).
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for (i, t) in out.memory.times.iter().enumerate() {
        if let Some(j) = bdf.memory.times.iter().position(|tb| tb == t) {
            worst = worst.max((v[i] - v_bdf[j]).abs());
            compared += 1;
        }
    }
    println!("driver_us06: bdf and dopri5 speeds differ by at most {worst:.2e} m/s over {compared} rows");
    assert!(compared >= 400, "{compared} common rows: the 0.5 s grid over 200 s");
    assert!(worst < 1e-4, "bdf and dopri5 speeds differ by {worst} m/s");
}

fn check_driver_follows_us06(out: &Outcome, solver: &str) {
    let target = out.series("cycle.speed_mph");
    let v = out.series("vehicle.out");
    let throttle = out.series("driver.throttle");
    let brake = out.series("driver.brake");
    let n = v.len();
    let (mut sum_sq, mut worst, mut worst_t): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let e = (v[i] - target[i]).abs();
        sum_sq += e * e;
        if e > worst {
            worst = e;
            worst_t = out.memory.times[i];
        }
        assert!(!(throttle[i] > 0.0 && brake[i] > 0.0), "both pedals at t = {}", out.memory.times[i]);
        assert!((0.0..=1.0).contains(&throttle[i]) && (0.0..=1.0).contains(&brake[i]));
    }
    let rms = (sum_sq / n as f64).sqrt();
    let peak = target.iter().copied().fold(0.0, f64::max);
    println!(
        "driver_us06 (0-200 s, {solver}): RMS speed error {rms:.4} m/s, max {worst:.4} m/s at t = {worst_t} s, peak target {peak:.2} m/s"
    );
    assert!(peak > 30.0, "the segment reaches US06 highway speed");
    assert!(rms < 0.25, "RMS speed error {rms} m/s");
    assert!(worst < 1.0, "max speed error {worst} m/s");
}
