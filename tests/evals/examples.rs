//! The validation models in models/examples against their closed-form solutions.

use crate::common::{model_path, run_model, run_ok};
use blocksim_engine::SimError;

#[test]
fn oscillator_matches_the_damped_closed_form() {
    let out = run_ok("models/examples/oscillator.toml");
    let (m, k, c, x0): (f64, f64, f64, f64) = (2.0, 800.0, 8.0, 0.01);
    let wn = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let exact =
        |t: f64| x0 * (-zeta * wn * t).exp() * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin());
    let exact_v = |t: f64| -x0 * wn / (1.0 - zeta * zeta).sqrt() * (-zeta * wn * t).exp() * (wd * t).sin();
    let x = out.series("position.out");
    let v = out.series("velocity.out");
    let mut worst: (f64, f64) = (0.0, 0.0);
    for (i, &t) in out.memory.times.iter().enumerate() {
        worst.0 = worst.0.max((x[i] - exact(t)).abs());
        worst.1 = worst.1.max((v[i] - exact_v(t)).abs());
    }
    assert_eq!(out.memory.times.len(), 2001, "1 ms grid over 2 s");
    // rtol 1e-10 on a 10 mm, 0.2 m/s motion.
    assert!(worst.0 < 1e-10, "position error {:e} m", worst.0);
    assert!(worst.1 < 1e-8, "velocity error {:e} m/s", worst.1);
}

const H0: f64 = 10.0;
const G: f64 = 9.81;
const E: f64 = 0.8;

fn first_impact() -> (f64, f64) {
    let t1 = (2.0 * H0 / G).sqrt();
    (t1, G * t1)
}

#[test]
fn bouncing_ball_bounce_times_and_heights() {
    let out = run_ok("models/examples/bouncing_ball.toml");
    let (t1, v1) = first_impact();
    let events = &out.result.events;
    // Impacts before 10 s: t_n = t1 + sum_{k=1}^{n-1} 2 e^k v1 / g.
    let mut expected = vec![t1];
    while let Some(&last) = expected.last() {
        let next = last + 2.0 * E.powi(expected.len() as i32) * v1 / G;
        if next > 10.0 {
            break;
        }
        expected.push(next);
    }
    assert_eq!(events.len(), expected.len(), "{events:?}");
    for (n, (ev, t)) in events.iter().zip(&expected).enumerate() {
        assert_eq!(ev.block, "ball");
        assert!((ev.t - t).abs() < 1e-8, "impact {}: {} vs {t}", n + 1, ev.t);
    }
    // Apex between impacts n and n+1 is h0 e^(2n); the 10 ms grid sees it within g dt^2 / 8.
    let height = out.series("ball.height");
    for n in 1..expected.len() {
        let apex = out
            .memory
            .times
            .iter()
            .zip(&height)
            .filter(|(t, _)| **t > expected[n - 1] && **t < expected[n])
            .map(|(_, h)| *h)
            .fold(f64::NEG_INFINITY, f64::max);
        let exact = H0 * E.powi(2 * n as i32);
        assert!((apex - exact).abs() < G * 0.01f64.powi(2) / 8.0 + 1e-9, "apex {n}: {apex} vs {exact}");
    }
    // Both sides of every event are recorded: the speed flips sign at the impact time.
    let v = out.series("ball.velocity");
    let at = out.memory.times.iter().position(|t| *t == events[0].t).expect("left side of the first impact");
    assert_eq!(out.memory.times[at + 1], events[0].t, "right side at the same time");
    assert!((v[at] + v1).abs() < 1e-6 && (v[at + 1] - E * v1).abs() < 1e-6, "{} -> {}", v[at], v[at + 1]);
}

#[test]
fn bouncing_ball_reports_zeno_chattering_and_keeps_the_samples() {
    let out = run_model(&model_path("models/examples/bouncing_ball.toml"), &[], Some(20.0), &mut []).unwrap();
    let (t1, v1) = first_impact();
    let zeno = t1 + 2.0 * v1 * E / (G * (1.0 - E));
    match &out.result.outcome {
        Err(SimError::Chattering { t, blocks, .. }) => {
            assert_eq!(blocks, &vec!["ball".to_string()]);
            assert!((t - zeno).abs() < 1e-3, "stopped at {t}, Zeno time {zeno}");
            let last = *out.memory.times.last().unwrap();
            assert!((last - t).abs() < 1e-12, "samples up to the failure: last {last}, failed at {t}");
        }
        other => panic!("expected chattering, got {other:?}"),
    }
    // The chattering monitor stops the run once the intervals between events have kept
    // shrinking and fall below 1e-6 of the time (engine/src/defaults.rs): bounce n comes
    // 2 e^n v1 / g after bounce n - 1, so that is bounce ln(1e-6 t_zeno g / (2 v1)) / ln(e).
    let bounces = *out.series("ball.bounces").last().unwrap();
    let expected = ((1e-6 * zeno * G / (2.0 * v1)).ln() / E.ln()).ceil();
    assert!((bounces - expected).abs() <= 1.0, "{bounces} bounces before the events piled up, expected {expected}");
}

#[test]
fn sampled_pi_matches_the_exact_discrete_solution() {
    let out = run_ok("models/examples/sampled_pi.toml");
    let (t_s, kp, ki, k, tau) = (1e-3, 0.8, 40.0, 2.0, 0.05);
    let a = f64::exp(-t_s / tau);
    let (mut y, mut integral) = (0.0, 0.0);
    let plant = out.series("plant.out");
    let control = out.series("control.out");
    assert_eq!(out.memory.times.len(), 301);
    let mut worst: f64 = 0.0;
    for (i, &t) in out.memory.times.iter().enumerate() {
        assert!((t - i as f64 * t_s).abs() < 1e-12, "one row per sample");
        let e = 1.0 - y;
        let u = kp * e + integral;
        worst = worst.max((plant[i] - y).abs());
        assert!((control[i] - u).abs() < 1e-9, "u at sample {i}: {} vs {u}", control[i]);
        y = a * y + k * (1.0 - a) * u;
        integral += ki * t_s * e;
    }
    assert!(worst < 1e-9, "plant output error {worst:e}");
}

#[test]
fn algebraic_loop_is_solved_at_every_sample() {
    let out = run_ok("models/examples/algebraic_loop.toml");
    let x = out.series("x.out");
    let y = out.series("y.out");
    for (k, (&xk, &yk)) in x.iter().zip(&y).enumerate() {
        assert!((yk + yk.powi(3) - xk).abs() < 1e-10, "row {k}: y + y^3 = {} vs x = {xk}", yk + yk.powi(3));
    }
    // x' = -y with y = g(x), g the inverse of y + y^3: integrate dx/dy form exactly:
    // dt = -dx / y = -(1 + 3 y^2) dy / y  =>  t = ln(y0 / y) + 1.5 (y0^2 - y^2).
    let y0 = y[0];
    assert!((y0 - 1.0).abs() < 1e-12, "y0 + y0^3 = 2 has the root 1");
    for (k, &t) in out.memory.times.iter().enumerate() {
        let t_exact = (y0 / y[k]).ln() + 1.5 * (y0 * y0 - y[k] * y[k]);
        assert!((t - t_exact).abs() < 1e-7, "t = {t}: the solution's own clock says {t_exact}");
    }
}

#[test]
fn bounce_times_with_every_solver_fixed_step_ones_included() {
    // The ball's motion is a parabola, which rk4 and ode14x (order 4) integrate exactly
    // and the variable-step methods to their tolerance; each zero crossing is located
    // inside the step, the step is cut there and a fixed grid resumes after it.
    let (t1, v1) = first_impact();
    let expected: Vec<f64> = (0..5)
        .scan(t1, |t, n| {
            let now = *t;
            *t += 2.0 * E.powi(n + 1) * v1 / G;
            Some(now)
        })
        .filter(|&t| t < 7.5)
        .collect();
    for (method, step, tol) in [
        ("rk4", Some(1e-3), 1e-9),
        ("ode14x", Some(1e-3), 1e-9),
        ("radau5", None, 1e-6),
        ("bdf", None, 1e-5),
        ("dopri5", None, 1e-8),
    ] {
        let lib = blocksim_blocks::library();
        let mut sim =
            blocksim_engine::Simulation::from_path(model_path("models/examples/bouncing_ball.toml"), &[], &lib)
                .unwrap();
        sim.set_stop_time(7.5).unwrap();
        let spec = sim.spec_mut();
        spec.solver.method = blocksim_solvers::Method::from_name(method).unwrap();
        spec.solver.options.step = step;
        spec.solver.options.rtol = 1e-10;
        spec.solver.options.atol = 1e-10;
        let mut memory = blocksim_engine::MemorySink::default();
        let r = sim.run(&mut [&mut memory]);
        assert!(r.outcome.is_ok(), "{method}: {:?}", r.outcome);
        assert_eq!(r.events.len(), expected.len(), "{method}: {:?}", r.events);
        for (ev, t) in r.events.iter().zip(&expected) {
            assert!((ev.t - t).abs() < tol, "{method}: impact at {} vs {t}", ev.t);
        }
        // The 10 ms output grid is intact around the events.
        for k in 0..=750 {
            let t = k as f64 * 0.01;
            assert!(memory.times.iter().any(|x| (x - t).abs() < 1e-12), "{method}: grid point {t} missing");
        }
    }
}
