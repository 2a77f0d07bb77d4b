//! Reliability of `blocksim run`, through the command line as a user meets it:
//!
//! - numerical faults are reported, never silent and never a panic: a NaN or infinity
//!   in an output or a derivative, step-size underflow, a Newton iteration that does not
//!   converge, chattering events, a division by zero (models in tests/models/faults/);
//! - nothing is lost: a run that fails or is interrupted (Ctrl-C) keeps every sample up
//!   to where it stopped, ends its CSV with a line saying why, and exits non-zero;
//! - the same model and options give byte-identical CSV, also on a loaded machine;
//! - peak memory does not grow with the length of a run (the CSV streams);
//! - absurd inputs run or stop with a clear message within seconds.
//!
//! Every run has a wall-clock limit and is killed past it, so a hang fails the test
//! rather than the suite. Tests marked `#[ignore = "needs engine fix: ..."]` assert the
//! required behaviour that blocksim does not have yet.

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_blocksim");

/// What a limited run of the CLI did.
#[derive(Debug)]
struct Run {
    /// `None` when it was killed (timed out) or died of a signal.
    code: Option<i32>,
    stdout: String,
    stderr: String,
    elapsed: Duration,
    timed_out: bool,
    /// Peak resident set (VmHWM), KiB, as last read while it ran.
    peak_rss_kib: u64,
}

impl Run {
    #[track_caller]
    fn expect_code(&self, code: i32) -> &Self {
        assert!(!self.timed_out, "still running after {:?}; stderr:\n{}", self.elapsed, self.stderr);
        assert_eq!(self.code, Some(code), "exit code; stderr:\n{}\nstdout:\n{}", self.stderr, self.stdout);
        assert!(!self.stderr.contains("panicked"), "{}", self.stderr);
        self
    }

    #[track_caller]
    fn expect_stderr(&self, parts: &[&str]) -> &Self {
        for p in parts {
            assert!(self.stderr.contains(p), "expected `{p}` in:\n{}", self.stderr);
        }
        self
    }
}

/// Peak resident set of a running process, KiB.
fn vm_hwm(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn spawn(args: &[&str]) -> std::process::Child {
    Command::new(BIN)
        .args(args)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start blocksim")
}

fn drain(pipe: Option<impl Read + Send + 'static>) -> thread::JoinHandle<String> {
    thread::spawn(move || {
        let mut s = Vec::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_end(&mut s);
        }
        String::from_utf8_lossy(&s).into_owned()
    })
}

/// Wait for `child`, killing it after `limit`; `on_tick` runs every few milliseconds.
fn supervise(mut child: std::process::Child, limit: Duration, on_tick: &mut dyn FnMut(u32, Duration)) -> Run {
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    let start = Instant::now();
    let pid = child.id();
    let mut peak = 0;
    let mut timed_out = false;
    let status = loop {
        if let Some(kib) = vm_hwm(pid) {
            peak = peak.max(kib);
        }
        if let Some(s) = child.try_wait().expect("wait") {
            break Some(s);
        }
        if start.elapsed() > limit {
            timed_out = true;
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        on_tick(pid, start.elapsed());
        thread::sleep(Duration::from_millis(2));
    };
    Run {
        code: status.and_then(|s| s.code()),
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
        elapsed: start.elapsed(),
        timed_out,
        peak_rss_kib: peak,
    }
}

fn run(args: &[&str], limit: Duration) -> Run {
    supervise(spawn(args), limit, &mut |_, _| {})
}

/// A fresh scratch directory for one test, removed when it passes.
fn scratch(test: &str) -> common::Scratch {
    common::Scratch::new(&format!("reliability-{test}"))
}

fn fault(name: &str) -> String {
    common::model_path(&format!("tests/models/faults/{name}.toml")).to_string_lossy().into_owned()
}

fn example(name: &str) -> String {
    common::model_path(&format!("models/examples/{name}.toml")).to_string_lossy().into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// The time `t = <number>` right after `prefix` in `text`.
#[track_caller]
fn time_after(text: &str, prefix: &str) -> f64 {
    let at = text.find(prefix).unwrap_or_else(|| panic!("no `{prefix}` in:\n{text}")) + prefix.len();
    let rest = &text[at..];
    let end = rest.find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c))).unwrap_or(rest.len());
    rest[..end].parse().unwrap_or_else(|_| panic!("no number after `{prefix}` in:\n{text}"))
}

/// A CSV written by a run: the header, the data rows, and the closing `# error` line.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
    error: Option<String>,
}

impl Csv {
    #[track_caller]
    fn read(path: &Path) -> Csv {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(text.ends_with('\n'), "{} does not end with a complete line", path.display());
        let mut lines = text.lines();
        let header: Vec<String> = lines.next().expect("a header").split(',').map(str::to_string).collect();
        assert_eq!(header[0], "time [s]");
        let mut rows = Vec::new();
        let mut error = None;
        for line in lines {
            assert!(error.is_none(), "a line after the error line: {line}");
            if line.starts_with('#') {
                error = Some(line.to_string());
                continue;
            }
            let row: Vec<f64> = line.split(',').map(|v| v.parse().unwrap_or_else(|_| panic!("{line}"))).collect();
            assert_eq!(row.len(), header.len(), "{line}");
            rows.push(row);
        }
        Csv { header, rows, error }
    }

    fn column(&self, name: &str) -> Vec<f64> {
        let i = self.header.iter().position(|h| h == name || h.starts_with(&format!("{name} ["))).expect(name);
        self.rows.iter().map(|r| r[i]).collect()
    }

    /// A run that failed at `t_fail`: the CSV ends with `# error at t = t_fail s: ...`
    /// saying `why`, and has every point of the output grid (spacing `grid`) up to
    /// `t_fail`, in order; nothing after it.
    #[track_caller]
    fn expect_failed_at(&self, grid: f64, why: &str) -> f64 {
        let line = self.error.as_deref().expect("the CSV ends with a `# error` line");
        assert!(line.starts_with("# error at t = "), "{line}");
        assert!(line.contains(why), "expected `{why}` in {line}");
        let t_fail = time_after(line, "# error at t = ");
        let times: Vec<f64> = self.rows.iter().map(|r| r[0]).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "times go backwards");
        let last = *times.last().expect("at least the first sample");
        assert!(last <= t_fail * (1.0 + 1e-12), "a sample at {last} after the failure at {t_fail}");
        let n = (t_fail / grid + 1e-9).floor() as usize;
        let mut j = 0;
        for k in 0..=n {
            let tg = k as f64 * grid;
            while j < times.len() && times[j] < tg - 1e-9 * tg.max(1.0) {
                j += 1;
            }
            assert!(
                j < times.len() && (times[j] - tg).abs() <= 1e-9 * tg.max(1.0),
                "grid point t = {tg} is missing (failure at {t_fail})"
            );
        }
        t_fail
    }
}

// ---- 2. numerical faults are reported -------------------------------------------------

/// Run a fault model into a CSV; it must fail with exit code 1.
fn run_fault(name: &str, extra: &[&str]) -> (Run, Csv) {
    let dir = scratch(name);
    let csv = dir.join("out.csv");
    let model = fault(name);
    let mut args = vec!["run", model.as_str(), "--csv", s(&csv), "--quiet"];
    args.extend_from_slice(extra);
    let r = run(&args, Duration::from_secs(30));
    r.expect_code(1);
    assert!(r.stderr.contains("the samples up to t = "), "{}", r.stderr);
    let data = Csv::read(&csv);
    (r, data)
}

#[test]
fn nan_in_an_output_names_block_port_and_time() {
    let (r, csv) = run_fault("nan_output", &[]);
    r.expect_stderr(&["output `root.y` is NaN at t = 1.0"]);
    let t = csv.expect_failed_at(0.01, "`root.y` is NaN");
    assert!((1.0..1.01).contains(&t), "{t}");
}

#[test]
fn nan_in_a_derivative_names_block_state_and_time() {
    let (r, csv) = run_fault("nan_derivative", &[]);
    r.expect_stderr(&["derivative of state `x` of block `decay` is NaN at t = 1.0"]);
    csv.expect_failed_at(0.01, "is NaN");
}

#[test]
fn infinity_in_an_output_names_block_port_and_time() {
    let (r, csv) = run_fault("division_by_zero", &[]);
    r.expect_stderr(&["output `recip.r` is inf at t = 1.0"]);
    csv.expect_failed_at(0.01, "`recip.r` is inf");
    // Every recorded value is finite: the infinity stopped the run, it was not written.
    assert!(csv.column("recip.r").iter().all(|v| v.is_finite()));
}

#[test]
fn division_by_zero_names_block_and_expression() {
    let (r, _) = run_fault("division_by_zero", &[]);
    r.expect_stderr(&["division by zero", "recip", "1/floor(x)"]);
}

#[test]
fn division_by_zero_in_a_parameter_is_a_model_error_at_the_place() {
    let model = fault("division_by_zero_parameter");
    let r = run(&["run", &model, "--quiet"], Duration::from_secs(30));
    r.expect_code(2).expect_stderr(&["division_by_zero_parameter.toml:11:", "division by zero"]);
}

#[test]
fn step_size_underflow_gives_the_time() {
    let (r, csv) = run_fault("step_underflow", &[]);
    r.expect_stderr(&["step size underflow at t = "]);
    let t = time_after(&r.stderr, "step size underflow at t = ");
    assert!((0.999..1.0001).contains(&t), "the singularity is at t = 1 s, the underflow at {t}");
    csv.expect_failed_at(0.01, "step size underflow");
}

#[test]
fn step_size_underflow_names_the_state_with_the_largest_error() {
    let (r, _) = run_fault("step_underflow", &[]);
    assert!(
        r.stderr.contains("blowup.x") || r.stderr.contains("state `x` of block `blowup`"),
        "the state with the largest error should be named:\n{}",
        r.stderr
    );
}

#[test]
fn newton_divergence_in_an_algebraic_loop_names_the_blocks_and_the_residual() {
    let (r, csv) = run_fault("newton_divergence", &[]);
    r.expect_stderr(&["algebraic loop of y, square", "did not converge at t = 0 s", "(residual "]);
    let residual = time_after(&r.stderr, "(residual ");
    assert!(residual > 0.1, "{residual}");
    csv.expect_failed_at(0.01, "did not converge");
}

#[test]
fn newton_divergence_of_algebraic_equations_names_the_block_and_the_residual() {
    let (r, _) = run_fault("newton_dae", &[]);
    r.expect_stderr(&["the algebraic equations of circle did not converge at t = 0 s (residual "]);
}

#[test]
fn chattering_names_blocks_times_and_count() {
    let (r, csv) = run_fault("chattering", &[]);
    r.expect_stderr(&["chattering: ", " events between t = ", "(blocks: ball)"]);
    let count = time_after(&r.stderr, "chattering: ");
    assert!(count >= 9.0, "at least the 9 events of a shrinking sequence: {count}");
    let t = time_after(&r.stderr, " s and t = ");
    // The Zeno time of the bounces: t1 (1 + 2e/(1-e)), t1 = sqrt(2 h0/g).
    let zeno = (2.0f64 / 9.81).sqrt() * (1.0 + 2.0 * 0.8 / 0.2);
    assert!((t - zeno).abs() < 1e-3, "stopped at {t}, Zeno time {zeno}");
    csv.expect_failed_at(0.01, "chattering");
    assert!(csv.column("ball.height").iter().all(|&h| h > -1e-9), "the ball went through the floor");
}

#[test]
fn fast_decaying_zeno_is_reported_as_chattering() {
    let dir = scratch("zeno_fast");
    let csv = dir.join("out.csv");
    let r = run(&["run", &fault("zeno_fast_decay"), "--csv", s(&csv), "--quiet"], Duration::from_secs(30));
    r.expect_code(1).expect_stderr(&["chattering", "ball"]);
    let data = Csv::read(&csv);
    let t = data.expect_failed_at(0.01, "chattering");
    assert!((t - 1.3546).abs() < 1e-3, "{t}");
    assert!(data.column("ball.height").iter().all(|&h| h > -1e-9), "the ball went through the floor");
}

#[test]
fn a_unit_exponent_of_minus_128_is_an_error_not_a_panic() {
    // fuzz/regressions/load_model/dim_exponent_minus_128.toml: -128 fits an i8 but has no
    // negation; displaying such a dimension in the mismatch message overflowed.
    let model = common::model_path("fuzz/regressions/load_model/dim_exponent_minus_128.toml");
    run(&["check", s(&model)], Duration::from_secs(30)).expect_code(2).expect_stderr(&["unit exponent is too large"]);
    let dir = scratch("dim128");
    let path = dir.join("model.toml");
    std::fs::write(&path, "[simulation]\nstop_time = 1\n[parameters]\nx = \"1 m\"\na = \"2^3^-x^-128\"\n").unwrap();
    run(&["check", s(&path)], Duration::from_secs(30))
        .expect_code(2)
        .expect_stderr(&["cannot raise length (m) to the power -128"]);
}

#[test]
fn a_unit_exponent_whose_dimension_overflows_is_an_error_not_a_panic_or_a_wrong_unit() {
    // fuzz/regressions/load_model/unit_exponent_overflow.toml: m^3 to the 812831128th
    // overflowed the exponent's i32 product.
    let model = common::model_path("fuzz/regressions/load_model/unit_exponent_overflow.toml");
    run(&["check", s(&model)], Duration::from_secs(30))
        .expect_code(2)
        .expect_stderr(&["unit_exponent_overflow.toml:12:", "unit exponent is too large"]);
}

#[test]
fn a_signal_unit_beyond_the_exponents_units_have_is_unknown_not_a_panic_or_a_wrong_unit() {
    // m^100 times m^100: the product's unit overflowed its exponent (a panic with
    // overflow checks; `[1/m^56]` in the CSV header without).
    let dir = scratch("unit_product_overflow");
    let (model, csv) = (dir.join("model.toml"), dir.join("out.csv"));
    std::fs::write(
        &model,
        "[simulation]\nstop_time = \"1 s\"\n\n[blocks.a]\ntype = \"constant\"\nvalue = \"1 m^100\"\n\n\
         [blocks.p]\ntype = \"product\"\n\n[connections]\ns = [\"a.out -> p.in1\", \"a.out -> p.in2\"]\n",
    )
    .unwrap();
    run(&["run", s(&model), "--csv", s(&csv), "--quiet"], Duration::from_secs(30)).expect_code(0);
    let header = std::fs::read_to_string(&csv).unwrap().lines().next().unwrap().to_string();
    assert_eq!(header, "time [s],a.out [m^100],p.out", "the product's unit is not known");
}

/// A run of `model` with `args` that finishes; its standard error.
fn stderr_of_run(model: &str, args: &[&str]) -> String {
    let mut all = vec!["run", model];
    all.extend_from_slice(args);
    let r = run(&all, Duration::from_secs(120));
    assert!(!r.timed_out && r.code.is_some(), "{r:?}");
    r.stderr
}

/// The step against the stability limit: forward Euler on tau y' = u - y is stable up
/// to h = 2 tau (2 ms), RK4 up to 2.785 tau. Beyond, the decaying mode grows by
/// |R(-h/tau)| every step, and the run says so, with the limit.
#[test]
fn an_explicit_step_beyond_the_stability_limit_is_a_warning_with_the_limit() {
    let model = common::model_path("tests/models/physics/stiff_decay.toml").to_string_lossy().into_owned();
    for (solver, stable, unstable, limit, growth) in
        [("euler", "1.9 ms", "2.5 ms", "2 ms", "1.500e0"), ("rk4", "2.7 ms", "2.9 ms", "2.785 ms", "1.187e0")]
    {
        let err = stderr_of_run(&model, &["--solver", solver, "--step", stable, "--quiet"]);
        assert!(!err.contains("warning"), "{solver} at {stable}: {err}");
        let err = stderr_of_run(&model, &["--solver", solver, "--step", unstable, "--quiet"]);
        let warning = err.lines().find(|l| l.starts_with("warning: lag:")).unwrap_or_else(|| panic!("{err}"));
        for part in [
            &format!("the {solver} step of {unstable} is beyond the method's stability limit") as &str,
            "eigenvalue -1.000e3 1/s, in lag.",
            &format!("multiplies by {growth} instead"),
            &format!("all stay bounded for steps up to {limit}"),
        ] {
            assert!(warning.contains(part), "{solver}: expected `{part}` in {warning}");
        }
        assert!(err.contains("use an implicit solver"), "{err}");
    }
    // Implicit methods are stable there, and variable-step ones shorten their steps.
    for solver in ["backward_euler", "trapezoidal", "ode14x"] {
        let err = stderr_of_run(&model, &["--solver", solver, "--step", "10 ms", "--quiet"]);
        assert!(!err.contains("warning"), "{solver}: {err}");
    }
    assert!(!stderr_of_run(&model, &["--solver", "dopri5", "--quiet"]).contains("warning"));
}

/// The issue's case: amt4 under Euler at its 1 ms step ends with pressures of -2e8 bar.
/// The warning names hydraulic states and a stable step; at its own solver, none.
#[test]
fn euler_on_amt4_says_its_step_is_unstable() {
    let amt4 = common::model_path("models/amt4.toml").to_string_lossy().into_owned();
    let err = stderr_of_run(&amt4, &["--solver", "euler", "--quiet"]);
    let warning =
        err.lines().find(|l| l.contains("beyond the method's stability limit")).unwrap_or_else(|| panic!("{err}"));
    assert!(warning.contains("at t = 0 s the euler step of 1 ms"), "{warning}");
    assert!(!stderr_of_run(&amt4, &["--quiet"]).contains("warning"));
}

/// A fixed step longer than a sample period runs at the period: 10 ms with the 1 ms
/// controller of sampled_pi takes 300 steps over 0.3 s, not 30. The run says so; a step
/// that does not divide the period is irregular, and says so too.
#[test]
fn a_fixed_step_that_sample_hits_shorten_is_a_warning() {
    let model = example("sampled_pi");
    let r = run(&["run", &model, "--solver", "rk4", "--step", "10 ms"], Duration::from_secs(60));
    r.expect_code(0).expect_stderr(&[
        "warning: integral, sampler: the fixed step of 10 ms is longer than the sample period of 1 ms",
        "it steps at 1 ms at most (10 times as many steps as the step says)",
        "help: write step = \"1 ms\"",
    ]);
    assert!(r.stdout.contains(" 300 steps "), "{}", r.stdout);
    let r = run(&["run", &model, "--solver", "rk4", "--step", "0.4 ms", "--quiet"], Duration::from_secs(60));
    r.expect_code(0).expect_stderr(&["the sample period of 1 ms is not a multiple of the fixed step of 400 us"]);
    for step in ["1 ms", "0.5 ms"] {
        let err = stderr_of_run(&model, &["--solver", "rk4", "--step", step, "--quiet"]);
        assert!(!err.contains("warning"), "{step}: {err}");
    }
}

// ---- 3. nothing is lost ---------------------------------------------------------------

#[test]
fn ctrl_c_stops_cleanly_and_keeps_every_sample() {
    let dir = scratch("ctrl_c");
    let csv = dir.join("out.csv");
    let model = example("oscillator");
    // 1e8 steps: far longer than the test waits.
    let child = spawn(&["run", &model, "--solver", "rk4", "--step", "1 us", "--stop-time", "100 s", "--csv", s(&csv)]);
    let mut sent = false;
    let r = supervise(child, Duration::from_secs(20), &mut |pid, elapsed| {
        if !sent && elapsed > Duration::from_millis(1500) {
            sent = true;
            let ok = Command::new("kill").args(["-INT", &pid.to_string()]).status().map(|s| s.success());
            assert!(matches!(ok, Ok(true)), "kill -INT {pid}: {ok:?}");
        }
    });
    assert!(sent, "the run ended before Ctrl-C: {r:?}");
    r.expect_code(1).expect_stderr(&["interrupted at t = "]);
    assert!(r.elapsed < Duration::from_secs(10), "took {:?} to stop", r.elapsed);
    let data = Csv::read(&csv);
    let t = data.expect_failed_at(1e-3, "interrupted at t = ");
    assert!(t > 0.0 && t < 100.0, "{t}");
    assert_eq!(t, time_after(&r.stderr, "interrupted at t = "));
}

/// 1e7 s on a 10 ms grid is 1e9 rows (the issue's 33 GB CSV): refused before the run
/// starts, with the estimate, and the CSV says so.
#[test]
fn a_runaway_output_is_refused_up_front_with_the_estimate() {
    let dir = scratch("runaway_refused");
    let csv = dir.join("out.csv");
    let r = run(&["run", &fault("runaway_output"), "--csv", s(&csv), "--quiet"], Duration::from_secs(30));
    r.expect_code(1).expect_stderr(&[
        "recording every 10 ms over 1e7 s would write 1.000e9 rows of 3 values",
        "3.00e9 values, some 45 GB as CSV",
        "more than the limit of 2e8 values",
        "--allow-large-output",
    ]);
    assert!(r.elapsed < Duration::from_secs(5), "took {:?} to refuse", r.elapsed);
    let data = Csv::read(&csv);
    assert!(data.rows.is_empty(), "{} rows written", data.rows.len());
    assert!(data.error.is_some_and(|e| e.contains("more than the limit")));
    // Without an output grid a fixed-step run records every step: 1.5e8 steps (within
    // the step limit) of 3 values.
    let stiff = common::model_path("tests/models/physics/stiff_decay.toml").to_string_lossy().into_owned();
    let r = run(&["run", &stiff, "--step", "1 us", "--stop-time", "150 s", "--quiet"], Duration::from_secs(30));
    r.expect_code(1).expect_stderr(&["recording every 1 us over 1.5e2 s would write 1.500e8 rows of 3 values"]);
}

/// Allowed, the same run writes 2e7 rows per solver step; SIGTERM (and Ctrl-C, above)
/// must still stop it within a moment, with the CSV complete up to where it stopped and
/// ended with the reason.
#[test]
fn sigterm_stops_a_run_inside_a_long_step() {
    let dir = scratch("runaway_sigterm");
    let csv = dir.join("out.csv");
    let child = spawn(&["run", &fault("runaway_output"), "--allow-large-output", "--csv", s(&csv), "--quiet"]);
    let mut sent_at = None;
    let r = supervise(child, Duration::from_secs(30), &mut |pid, elapsed| {
        if sent_at.is_none() && elapsed > Duration::from_millis(400) {
            sent_at = Some(elapsed);
            let ok = Command::new("kill").args(["-TERM", &pid.to_string()]).status().map(|s| s.success());
            assert!(matches!(ok, Ok(true)), "kill -TERM {pid}: {ok:?}");
        }
    });
    let sent_at = sent_at.unwrap_or_else(|| panic!("the run ended before SIGTERM: {r:?}"));
    r.expect_code(1).expect_stderr(&["interrupted at t = "]);
    assert!(r.elapsed - sent_at < Duration::from_secs(2), "took {:?} to stop", r.elapsed - sent_at);
    let data = Csv::read(&csv);
    let t = data.expect_failed_at(0.01, "interrupted at t = ");
    // Stopped inside the first long step (2e5 s), not at its end.
    assert!(t > 0.0 && t < 2e5, "{t}");
    assert_eq!(t, time_after(&r.stderr, "interrupted at t = "));
    assert!(data.column("flywheel.w").iter().all(|w| *w == 100.0));
}

#[test]
fn a_failed_run_says_where_its_samples_end() {
    // The CLI names the file and the time the samples reach, on stderr.
    let (r, csv) = run_fault("nan_derivative", &[]);
    let t_cli = time_after(&r.stderr, "the samples up to t = ");
    let t_csv = csv.expect_failed_at(0.01, "NaN");
    assert_eq!(t_cli, t_csv);
    assert!(r.stderr.contains("out.csv"), "{}", r.stderr);
}

// ---- 4. deterministic -----------------------------------------------------------------

/// CSV bytes of one run of `model`.
fn csv_bytes(dir: &Path, tag: &str, model: &str) -> Vec<u8> {
    let csv = dir.join(format!("{tag}.csv"));
    run(&["run", model, "--csv", s(&csv), "--quiet"], Duration::from_secs(60)).expect_code(0);
    std::fs::read(&csv).unwrap()
}

#[test]
fn output_is_byte_identical_run_after_run_and_under_load() {
    let dir = scratch("determinism");
    for name in ["bouncing_ball", "sampled_pi"] {
        let model = example(name);
        let first = csv_bytes(&dir, &format!("{name}-1"), &model);
        let second = csv_bytes(&dir, &format!("{name}-2"), &model);
        assert!(first.len() > 1000, "{name}: {} bytes", first.len());
        assert!(first == second, "{name}: two runs differ");

        // Again while the machine is busy: two spinning threads and a second simulation
        // in parallel.
        let stop = Arc::new(AtomicBool::new(false));
        let spinners: Vec<_> = (0..2)
            .map(|_| {
                let stop = stop.clone();
                thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    }
                    x
                })
            })
            .collect();
        let other = {
            let (dir, model) = (dir.to_path_buf(), model.clone());
            let tag = format!("{name}-parallel");
            thread::spawn(move || csv_bytes(&dir, &tag, &model))
        };
        let loaded = csv_bytes(&dir, &format!("{name}-3"), &model);
        let parallel = other.join().unwrap();
        stop.store(true, Ordering::Relaxed);
        for t in spinners {
            t.join().unwrap();
        }
        assert!(first == loaded, "{name}: the run under load differs");
        assert!(first == parallel, "{name}: the run in parallel differs");
    }
}

// ---- 5. bounded memory ----------------------------------------------------------------

/// Peak RSS (KiB) of a fixed-step run of `steps` steps of the oscillator, streaming to
/// a CSV; and the number of rows written.
fn streaming_run(dir: &Path, steps: u64) -> (u64, usize) {
    let csv = dir.join(format!("{steps}.csv"));
    let model = example("oscillator");
    // Step 10 us; the model's output grid is 1 ms.
    let stop = format!("{} s", steps as f64 * 1e-5);
    let r = run(
        &["run", &model, "--solver", "euler", "--step", "10 us", "--stop-time", &stop, "--csv", s(&csv), "--quiet"],
        Duration::from_secs(60),
    );
    r.expect_code(0);
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    (r.peak_rss_kib, rows)
}

#[test]
fn peak_memory_does_not_grow_with_the_run_length() {
    let dir = scratch("memory");
    let (short, short_rows) = streaming_run(&dir, 100_000);
    let (long, long_rows) = streaming_run(&dir, 1_000_000);
    assert_eq!((short_rows, long_rows), (1001, 10001));
    eprintln!("peak RSS: {short} KiB for 1e5 steps, {long} KiB for 1e6 steps");
    assert!(short > 0 && long > 0, "VmHWM not readable");
    assert!(
        (long as f64) <= 1.2 * short as f64 + 1024.0,
        "peak RSS grew from {short} KiB (1e5 steps) to {long} KiB (1e6 steps)"
    );
}

// ---- 6. limits --------------------------------------------------------------------------

#[test]
fn a_billion_step_fixed_step_run_stops_with_a_clear_message_within_seconds() {
    let model = example("oscillator");
    let r = run(
        &["run", &model, "--solver", "rk4", "--step", "1 ns", "--stop-time", "1 s", "--quiet"],
        Duration::from_secs(10),
    );
    assert!(!r.timed_out, "still running after {:?}", r.elapsed);
    assert_ne!(r.code, Some(0));
    assert!(r.stderr.contains("steps"), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
}

/// A chain of `n` gains fed by a constant, logging only the last one.
fn chain_model(dir: &Path, n: usize) -> PathBuf {
    use std::fmt::Write as _;
    let mut t = String::new();
    let _ = writeln!(t, "[simulation]\nstop_time = \"1 ms\"\nsolver = {{ method = \"rk4\", step = \"0.1 ms\" }}");
    let _ = writeln!(t, "output = {{ step = \"1 ms\", signals = [\"g{}.out\"] }}\n", n - 1);
    let _ = writeln!(t, "[blocks.src]\ntype = \"constant\"\nvalue = 1.0\n");
    for i in 0..n {
        let _ = writeln!(t, "[blocks.g{i}]\ntype = \"gain\"\nk = 1.0\n");
    }
    let _ = writeln!(t, "[connections]\nchain = [\n\"src.out -> g0.in\",");
    for i in 1..n {
        let _ = writeln!(t, "\"g{}.out -> g{i}.in\",", i - 1);
    }
    t.push_str("]\n");
    let path = dir.join(format!("chain{n}.toml"));
    std::fs::write(&path, t).unwrap();
    path
}

#[test]
fn a_model_of_a_few_thousand_blocks_runs() {
    let dir = scratch("blocks_small");
    let path = chain_model(&dir, 2000);
    let csv = dir.join("out.csv");
    let r = run(&["run", s(&path), "--csv", s(&csv), "--quiet"], Duration::from_secs(30));
    r.expect_code(0);
    assert_eq!(Csv::read(&csv).column("g1999.out"), vec![1.0, 1.0]);
}

#[test]
fn a_model_of_100_000_blocks_runs_or_stops_within_seconds() {
    let dir = scratch("blocks_large");
    let path = chain_model(&dir, 100_000);
    let r = run(&["run", s(&path), "--quiet"], Duration::from_secs(30));
    assert!(!r.timed_out, "still running after {:?}", r.elapsed);
    assert!(matches!(r.code, Some(0 | 2)), "{r:?}");
    assert!(r.code == Some(0) || !r.stderr.trim().is_empty());
    assert!(r.peak_rss_kib < 4 << 20, "peak RSS {} KiB", r.peak_rss_kib);
}

#[test]
fn a_data_file_of_ten_million_rows_loads_within_seconds() {
    let dir = scratch("table_file");
    let csv = dir.join("table.csv");
    {
        use std::io::Write as _;
        let mut w = std::io::BufWriter::new(std::fs::File::create(&csv).unwrap());
        writeln!(w, "t,y").unwrap();
        for i in 0..10_000_000u32 {
            writeln!(w, "{i},{}", i % 7).unwrap();
        }
    }
    let model = dir.join("model.toml");
    std::fs::write(
        &model,
        "[simulation]\nstop_time = \"1 s\"\nsolver = { method = \"rk4\", step = \"1 ms\" }\noutput = { step = \"0.1 s\" }\n\n\
         [blocks.tab]\ntype = \"from_file\"\nfile = \"table.csv\"\n",
    )
    .unwrap();
    let r = run(&["run", s(&model), "--quiet"], Duration::from_secs(40));
    r.expect_code(0);
    eprintln!("1e7-row data file: {:?}, peak RSS {} KiB", r.elapsed, r.peak_rss_kib);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(r.peak_rss_kib < 2 << 20, "peak RSS {} KiB", r.peak_rss_kib);
}

#[test]
fn an_inline_table_of_ten_million_points_runs_or_stops_within_seconds() {
    use std::fmt::Write as _;
    let dir = scratch("table_inline");
    let n = 10_000_000;
    let mut t = String::with_capacity(200 << 20);
    t.push_str("[simulation]\nstop_time = \"1 s\"\nsolver = { method = \"rk4\", step = \"1 ms\" }\n\n");
    t.push_str("[blocks.c]\ntype = \"clock\"\n\n[blocks.lut]\ntype = \"lookup_1d\"\nbreakpoints = [");
    for i in 0..n {
        let _ = write!(t, "{i},");
    }
    t.push_str("]\ntable = [");
    for i in 0..n {
        let _ = write!(t, "{},", i % 7);
    }
    t.push_str("]\n\n[connections]\nc = [\"c.out -> lut.in\"]\n");
    let model = dir.join("model.toml");
    std::fs::write(&model, t).unwrap();
    let r = run(&["run", s(&model), "--quiet"], Duration::from_secs(30));
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!r.timed_out, "still running after {:?}", r.elapsed);
    assert!(matches!(r.code, Some(0 | 2)), "{r:?}");
    assert!(r.peak_rss_kib < 2 << 20, "peak RSS {} KiB", r.peak_rss_kib);
}

/// `levels` subsystem files, each instantiating the next `fan_out` times; the last holds
/// one constant.
fn nested_subsystems(dir: &Path, levels: usize, fan_out: usize) -> PathBuf {
    for i in 0..levels {
        let mut t = String::new();
        if i == 0 {
            t.push_str("[simulation]\nstop_time = \"1 ms\"\n\n");
        }
        for k in 0..fan_out {
            t.push_str(&format!("[blocks.s{k}]\ntype = \"level{}.toml\"\n\n", i + 1));
        }
        std::fs::write(dir.join(format!("level{i}.toml")), t).unwrap();
    }
    std::fs::write(dir.join(format!("level{levels}.toml")), "[blocks.c]\ntype = \"constant\"\nvalue = 1\n").unwrap();
    dir.join("level0.toml")
}

#[test]
fn deeply_nested_subsystems_stop_with_a_clear_message() {
    let dir = scratch("nested_deep");
    let top = nested_subsystems(&dir, 100, 1);
    run(&["check", s(&top)], Duration::from_secs(30))
        .expect_code(2)
        .expect_stderr(&["subsystems nest deeper than 32 levels"]);
    let dir = scratch("nested_ok");
    let top = nested_subsystems(&dir, 30, 1);
    let r = run(&["check", s(&top)], Duration::from_secs(30));
    r.expect_code(0);
    assert!(r.stdout.contains(&format!("{}c", "s0/".repeat(30))), "{}", r.stdout);
}

#[test]
fn exponentially_many_subsystem_instances_stop_with_a_clear_message() {
    let dir = scratch("nested_wide");
    let top = nested_subsystems(&dir, 24, 2);
    let r = run(&["check", s(&top)], Duration::from_secs(10));
    assert!(!r.timed_out, "still running after {:?} (peak RSS {} KiB)", r.elapsed, r.peak_rss_kib);
    r.expect_code(2);
}

#[test]
fn include_cycles_stop_with_a_clear_message() {
    let dir = scratch("cycles");
    std::fs::write(dir.join("self.toml"), "[simulation]\nstop_time = 1\n\n[blocks.me]\ntype = \"self.toml\"\n")
        .unwrap();
    run(&["check", s(&dir.join("self.toml"))], Duration::from_secs(30))
        .expect_code(2)
        .expect_stderr(&["include cycle: self.toml -> self.toml"]);
    std::fs::write(dir.join("a.toml"), "[simulation]\nstop_time = 1\n\n[blocks.x]\ntype = \"b.toml\"\n").unwrap();
    std::fs::write(dir.join("b.toml"), "[blocks.y]\ntype = \"c.toml\"\n").unwrap();
    std::fs::write(dir.join("c.toml"), "[blocks.z]\ntype = \"b.toml\"\n").unwrap();
    run(&["check", s(&dir.join("a.toml"))], Duration::from_secs(30))
        .expect_code(2)
        .expect_stderr(&["include cycle: b.toml -> c.toml -> b.toml"]);
}

#[test]
fn deeply_nested_values_and_expressions_are_refused() {
    let dir = scratch("deep_values");
    let cases = [
        ("array", format!("x = {}{}", "[".repeat(100_000), "]".repeat(100_000)), "recursion"),
        ("table", format!("x = {}1{}", "{a=".repeat(100_000), "}".repeat(100_000)), "recursion"),
        ("parens", format!("x = \"{}1{}\"", "(".repeat(100_000), ")".repeat(100_000)), "too deeply nested"),
        ("sum", format!("x = \"{}\"", vec!["1"; 100_000].join("+")), "too deeply nested"),
        ("unary", format!("x = \"{}1\"", "-!".repeat(50_000)), "too deeply nested"),
    ];
    for (name, params, why) in cases {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, format!("[simulation]\nstop_time = 1\n\n[parameters]\n{params}\n")).unwrap();
        let r = run(&["check", s(&path)], Duration::from_secs(30));
        r.expect_code(2).expect_stderr(&[why]);
    }
}

// ---------------------------------------------------------------------------------------
// Engagement and contact from exactly the threshold: a function that sits at exactly zero
// (a force `max(0, ...)` that has not begun to rise, a sleeve stopped on its ring, a
// piston on its stop, a volume at its vapour pressure) has no sign to change, and leaving
// zero must still be seen. Each model states its closed form.

fn physics(name: &str) -> common::Outcome {
    common::run_ok(&format!("tests/models/physics/{name}.toml"))
}

/// The time of the first event of `block` whose message contains `what`.
#[track_caller]
fn event_time(out: &common::Outcome, block: &str, what: &str) -> f64 {
    let events = &out.result.events;
    events.iter().find(|e| e.block == block && e.message.contains(what)).map(|e| e.t).unwrap_or_else(|| {
        let log: Vec<String> = events.iter().map(|e| format!("{} {} {}", e.t, e.block, e.message)).collect();
        panic!("no `{what}` event of {block}; events:\n{}", log.join("\n"))
    })
}

#[test]
fn a_clutch_closes_when_its_force_rises_from_exactly_zero() {
    let out = physics("clutch_force_from_zero");
    let slipping = event_time(&out, "clutch", "slipping");
    assert!((slipping - 0.1).abs() < 1e-9, "the clutch closes when F leaves 0 N at 0.1 s, not at {slipping}");
    // s(t) = s0 - n mu R k (1/J1 + 1/J2) (t - t0)^2 / 2 reaches zero at
    let t_lock = 0.1 + (2.0_f64 * 150.0 / (2.0 * 0.3 * 0.1 * 5000.0 * (1.0 / 0.2 + 1.0 / 1.5))).sqrt();
    let locked = event_time(&out, "clutch", "locked");
    assert!((locked - t_lock).abs() < 1e-7, "lock-up at {locked} s, closed form {t_lock} s");
    // Momentum conserved: J1 w1 + J2 w2 = (J1 + J2) w after lock-up.
    let w = out.series("engine.w");
    let w_locked = (0.2 * 200.0 + 1.5 * 50.0) / 1.7;
    assert!((w.last().unwrap() - w_locked).abs() < 1e-6, "{} vs {w_locked}", w.last().unwrap());
}

#[test]
fn a_sleeve_resting_on_its_ring_synchronises_when_the_force_rises_from_zero() {
    let out = physics("sleeve_at_ring_force_from_zero");
    let stopped = event_time(&out, "sync", "without axial force");
    assert!((stopped - 0.0125).abs() < 1e-9, "coasts 1 mm at 0.4 m/s: ring at 12.5 ms, not {stopped}");
    let synchronising = event_time(&out, "sync", "synchronising right");
    assert!(
        (synchronising - 0.05).abs() < 1e-6,
        "synchronises when the force leaves 0 N at 50 ms, not at {synchronising} s"
    );
    let x = out.series("sync.position");
    let x_max = x.iter().cloned().fold(f64::MIN, f64::max);
    assert!(x_max <= 3e-3 * (1.0 + 1e-12), "the blocker ring holds the sleeve at 3 mm, it reached {x_max} m");
    assert_eq!(*out.series("sync.phase").last().unwrap(), 1.0, "still synchronising at the end");
}

#[test]
fn an_engaged_dog_on_its_release_threshold_releases_when_the_pull_starts() {
    let out = physics("dog_engaged_pull_from_zero");
    let released = event_time(&out, "sync", "right dog released");
    assert!((released - 0.05).abs() < 1e-9, "released when the pull leaves 0 N at 50 ms, not at {released} s");
    // Pulled by F = k (t - t0) alone, the sleeve (no damping) moves back from x_dog as
    // k (t - t0)^3 / (6 m) and is back at the ring, 5 mm away, after (30 m mm / k)^(1/3).
    let neutral = event_time(&out, "sync", "sleeve back in neutral");
    let expected = 0.05 + (6.0 * 0.5 * 5e-3 / 2000.0_f64).cbrt();
    assert!((neutral - expected).abs() < 1e-7, "back in neutral at {neutral} s, closed form {expected} s");
}

#[test]
fn a_piston_on_its_stop_stays_there_when_pushed_into_it_from_zero_force() {
    let out = physics("piston_on_stop_force_from_zero");
    let at_stop = event_time(&out, "piston", "at lower stop");
    assert!((at_stop - 0.05).abs() < 1e-6, "held by the stop once the force pushes (50 ms), not at {at_stop} s");
    let x_min = out.series("piston.x").iter().cloned().fold(f64::MAX, f64::min);
    // Round-off of the located crossing only (the stops' own clearance is 1 pm).
    assert!(x_min >= -1e-12, "the piston went through its stop at 0 m to {x_min} m");
}

#[test]
fn a_volume_at_its_vapour_pressure_cavitates_when_drained_from_zero_flow() {
    let out = physics("volume_at_vapour_pressure");
    let clamped = event_time(&out, "chamber", "cavitation");
    assert!((clamped - 0.05).abs() < 1e-6, "clamped once the drain starts (50 ms), not at {clamped} s");
    let p_min = out.series("chamber.p").iter().cloned().fold(f64::MAX, f64::min);
    // Round-off of the located crossing only.
    assert!(p_min >= -1e-6, "the pressure fell below the vapour pressure 0 Pa to {p_min} Pa");
}

#[test]
fn a_run_that_cannot_advance_time_stops_and_names_the_states() {
    // 1e160 N m: the steps shrink to nothing at t = 0, where the solvers' underflow bound
    // (relative to |t|) does not apply; it used to spin there for minutes.
    let model = common::model_path("models/validation/clutch_lockup.toml");
    let r = run(&["run", s(&model), "--set", "T1=1e160"], Duration::from_secs(60));
    r.expect_code(1).expect_stderr(&["no progress at t = 0 s", "did not advance time", "engine.flange"]);
    assert!(r.elapsed < Duration::from_secs(20), "took {:?}", r.elapsed);
}

// ---- 7. no silent wrong physics: friction, grounds, initial speeds, tie-ups -------------
// (issue "No silent wrong physics", item 6 a-d; models in tests/models/faults/)

/// `file:line:column` of the first line of fault model `name` that starts with `line`,
/// at the column of `line`'s value (after `= `), as errors name it.
#[track_caller]
fn fault_location(name: &str, line: &str) -> String {
    let path = fault(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let (k, l) = text.lines().enumerate().find(|(_, l)| l.starts_with(line)).unwrap_or_else(|| panic!("no `{line}`"));
    let column = l.find("= ").map_or(1, |c| c + 3);
    format!("tests/models/faults/{name}.toml:{}:{column}", k + 1)
}

/// `blocksim check` and `blocksim run` of fault model `name` (with `--set` overrides).
fn check_and_run(name: &str, sets: &[&str]) -> (Run, Run) {
    let dir = scratch(name);
    let model = fault(name);
    let mut extra = Vec::new();
    for s in sets {
        extra.extend(["--set", *s]);
    }
    let check: Vec<&str> = ["check", model.as_str()].into_iter().chain(extra.iter().copied()).collect();
    let csv = dir.join("out.csv");
    let run_args: Vec<&str> =
        ["run", model.as_str(), "--csv", s(&csv), "--quiet"].into_iter().chain(extra.iter().copied()).collect();
    (run(&check, Duration::from_secs(30)), run(&run_args, Duration::from_secs(30)))
}

#[test]
fn a_friction_element_without_friction_is_an_error_naming_block_and_parameter() {
    for (name, block, param) in [
        ("clutch_without_kinetic_friction", "clutch", "mu_k"),
        ("clutch_without_static_friction", "clutch", "mu_s"),
        ("clutch_with_zero_friction_table", "clutch", "mu_table"),
        ("synchroniser_without_cone_friction", "sync", "mu"),
        ("actuator_without_clutch_friction", "actuator", "mu"),
    ] {
        let (check, run) = check_and_run(name, &[]);
        for r in [&check, &run] {
            r.expect_code(2).expect_stderr(&[
                &fault_location(name, &format!("{param} =")),
                &format!("in block `{block}`"),
                &format!("{param} = 0"),
                "help:",
            ]);
        }
    }
}

// ---- 7b. no silent wrong physics: changed initial speeds and tie-ups ---------------------
// (issue "No silent wrong physics", item 6 b-d; models in tests/models/faults/)

/// `model`'s text with `from` replaced by `to`, written to the scratch directory `test`
/// (returned with the file's path: the file lasts as long as the directory).
#[track_caller]
fn fault_variant(test: &str, model: &str, from: &str, to: &str) -> (common::Scratch, PathBuf) {
    let text = std::fs::read_to_string(fault(model)).unwrap_or_else(|e| panic!("{model}: {e}"));
    assert!(text.contains(from), "no `{from}` in {model}");
    let dir = scratch(test);
    let path = dir.join(format!("{model}.toml"));
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    (dir, path)
}

#[test]
fn a_spinning_shaft_held_by_grounds_warns_naming_block_speeds_and_grounds() {
    let (check, run) = check_and_run("spinning_shaft_on_two_grounds", &[]);
    for r in [&check, &run] {
        r.expect_code(0).expect_stderr(&[
            "warning: body, ground_a, ground_b: declared initial speed changed at the start: `body` 100 rad/s -> 0 rad/s",
            "`ground_a` (ground), `ground_b` (ground)",
            "help: `ground_a`, `ground_b` hold its shaft at rest",
        ]);
    }
}

#[test]
fn inconsistent_initial_speeds_across_a_gear_warn_with_declared_and_projected_speeds() {
    let name = "gear_with_inconsistent_speeds";
    let (check, simulated) = check_and_run(name, &[]);
    for r in [&check, &simulated] {
        r.expect_code(0).expect_stderr(&[
            "warning: input, output, mesh: declared initial speeds changed at the start: \
             `input` 10 rad/s -> 12 rad/s, `output` 10 rad/s -> 6 rad/s",
            "the engaged couplings `mesh` (mesh) do not allow the declared speeds, so the start projects them",
        ]);
    }
    // The run starts from the speeds the warning gives.
    let csv_dir = scratch("gear_with_inconsistent_speeds_csv");
    let csv_path = csv_dir.join("out.csv");
    run(&["run", &fault(name), "--csv", s(&csv_path), "--quiet"], Duration::from_secs(30)).expect_code(0);
    let csv = Csv::read(&csv_path);
    let (w_in, w_out) = (csv.column("input.w")[0], csv.column("output.w")[0]);
    assert!((w_in - 12.0).abs() < 1e-9 && (w_out - 6.0).abs() < 1e-9, "{w_in}, {w_out}");

    // Speeds the gear allows start as declared, without a word.
    let (check, _) = check_and_run(name, &["w_out=5 rad/s"]);
    check.expect_code(0);
    assert!(!check.stderr.contains("warning"), "{}", check.stderr);

    // A speed only one side declares: it stands, without a word, and the undeclared side
    // takes the speed the gear gives it (saying nothing of a shaft claims nothing).
    let (_one_sided_dir, one_sided) = fault_variant("one_declared_speed_across_a_gear", name, "w0 = \"w_out\"\n", "");
    let r = run(&["check", s(&one_sided)], Duration::from_secs(30));
    r.expect_code(0);
    assert!(!r.stderr.contains("warning"), "{}", r.stderr);
    let csv_dir = scratch("one_declared_speed_across_a_gear_csv");
    let csv_path = csv_dir.join("out.csv");
    run(&["run", s(&one_sided), "--csv", s(&csv_path), "--quiet"], Duration::from_secs(30)).expect_code(0);
    let csv = Csv::read(&csv_path);
    let (w_in, w_out) = (csv.column("input.w")[0], csv.column("output.w")[0]);
    assert!((w_in - 10.0).abs() < 1e-9 && (w_out - 5.0).abs() < 1e-9, "{w_in}, {w_out}");
}

#[test]
fn a_gear_loop_that_locks_shafts_against_each_other_is_an_error_naming_couplings_and_shafts() {
    for (name, block, first, second) in [
        ("gear_tie_up", "first", "`first` (mesh, ratio 2)", "`second` (mesh, ratio 3)"),
        ("clutch_tie_up_at_start", "mesh", "`mesh` (mesh, ratio 2)", "`bypass` (lock-up, ratio 1)"),
    ] {
        let (check, run) = check_and_run(name, &[]);
        for r in [&check, &run] {
            r.expect_code(2).expect_stderr(&[
                // At the first coupling of the loop.
                &format!("{}: tie-up: the engaged couplings", fault_location(name, &format!("[blocks.{block}]"))),
                first,
                second,
                "so they allow only standstill of shafts `input.flange",
                "output.flange_a",
                "help:",
            ]);
        }
    }
    // A loop whose ratios agree (two equal gears in parallel) is redundant, not a tie-up.
    let (_equal_dir, equal) = fault_variant("equal_gears_in_parallel", "gear_tie_up", "ratio = 3", "ratio = 2");
    let r = run(&["check", s(&equal)], Duration::from_secs(30));
    r.expect_code(0);
    assert!(!r.stderr.contains("tie-up"), "{}", r.stderr);
    // A clutch parallel to the gear that starts open is no tie-up either.
    let (_open_dir, open) =
        fault_variant("open_clutch_parallel_to_a_gear", "clutch_tie_up_at_start", "locked = true\n", "");
    let r = run(&["check", s(&open)], Duration::from_secs(30));
    r.expect_code(0);
    assert!(!r.stderr.contains("tie-up"), "{}", r.stderr);
}

#[test]
fn a_clutch_that_locks_into_a_tie_up_mid_run_stops_the_run_naming_time_couplings_and_shafts() {
    let (failed, csv) = run_fault("clutch_tie_up_mid_run", &[]);
    failed.expect_code(1).expect_stderr(&[
        "tie-up: the engaged couplings `mesh` (mesh, ratio 2), `bypass` (lock-up, ratio 1)",
        "standstill of shafts `input.flange",
        "output.flange_a",
    ]);
    // At the lock-up, t = 100 rad/s / (24 rad/s^2).
    let t = time_after(&failed.stderr, "at t = ");
    assert!((t - 100.0 / 24.0).abs() < 1e-6, "t = {t}; {}", failed.stderr);
    assert!(csv.error.as_deref().is_some_and(|e| e.contains("tie-up")), "{:?}", csv.error);
    assert!(csv.rows.iter().all(|r| r[0] <= t), "samples after the tie-up at {t}");
}

#[test]
fn shipped_models_start_as_declared_and_without_a_tie_up() {
    let models = common::repo_root().join("models");
    // Every model, not the subsystems they share (models/lib/).
    let mut dirs = vec![models.clone()];
    let mut files = Vec::new();
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() && !path.ends_with("lib") {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "toml") {
                files.push(path);
            }
        }
    }
    assert!(files.len() >= 10, "only {} models", files.len());
    for path in files {
        // (Some are parts meant for a bigger model and fail `check` on an unconnected
        // input; what matters here is only what their rotational network reports.)
        let r = run(&["check", s(&path)], Duration::from_secs(60));
        assert!(!r.timed_out && !r.stderr.contains("panicked"), "{}: {}", path.display(), r.stderr);
        for wrong in ["changed at the start", "tie-up"] {
            assert!(!r.stderr.contains(wrong), "{}: {}", path.display(), r.stderr);
        }
    }
}
