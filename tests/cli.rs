//! The command line as a user meets it: every kind of bad input gives file:line:column,
//! a snippet, a suggestion where one exists, and exit code 2; nothing panics.

mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

fn blocksim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_blocksim")).args(args).env("NO_COLOR", "1").output().expect("run blocksim")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Write a model into a fresh directory for this test: the directory (the files last as
/// long as it) and the first file's path.
fn model(test: &str, files: &[(&str, &str)]) -> (common::Scratch, PathBuf) {
    let dir = common::Scratch::new(&format!("cli-{test}"));
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let first = dir.join(files[0].0);
    (dir, first)
}

/// Line and column (1-based) of the first occurrence of `needle` in `text`.
fn line_col(text: &str, needle: &str) -> String {
    let at = text.find(needle).expect("needle in text");
    let line = text[..at].matches('\n').count() + 1;
    let col = at - text[..at].rfind('\n').map_or(0, |p| p + 1) + 1;
    format!("{line}:{col}")
}

/// Run `blocksim check` on a model and expect an error at `needle` whose message and
/// help contain `expect`.
fn expect_error(test: &str, text: &str, needle: &str, expect: &[&str]) {
    let (_dir, path) = model(test, &[("model.toml", text)]);
    let out = blocksim(&["check", path.to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "exit code; stderr:\n{err}");
    let location = format!("model.toml:{}", line_col(text, needle));
    assert!(err.contains(&location), "expected {location} in:\n{err}");
    for e in expect {
        assert!(err.contains(e), "expected `{e}` in:\n{err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

const SIM: &str = "[simulation]\nstop_time = \"1 s\"\n\n";

#[test]
fn toml_syntax_error() {
    let text = format!("{SIM}[blocks.a]\ntype = \"constant\"\nvalue = = 3\n");
    expect_error("syntax", &text, "= 3", &["TOML syntax"]);
}

#[test]
fn unknown_block_type_suggests_the_nearest() {
    let text = format!("{SIM}[blocks.a]\ntype = \"intgrator\"\n");
    expect_error("type", &text, "\"intgrator\"", &["unknown block type `intgrator`", "did you mean `integrator`?"]);
}

#[test]
fn unknown_parameter_suggests_the_nearest() {
    let text = format!("{SIM}[blocks.a]\ntype = \"constant\"\nvalu = 3\n");
    expect_error("param", &text, "valu", &["no parameter `valu`", "did you mean `value`?"]);
}

#[test]
fn missing_parameter() {
    let text = format!("{SIM}[blocks.g]\ntype = \"gain\"\n\n[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[connections]\ns = [\"c.out -> g.in\"]\n");
    expect_error("missing", &text, "[blocks.g]", &["needs parameter `k`"]);
}

#[test]
fn bad_unit() {
    let text = format!("{SIM}[blocks.a]\ntype = \"constant\"\nvalue = \"5 meterz\"\n");
    expect_error("unit", &text, "meterz", &["meterz"]);
}

#[test]
fn dimension_mismatch() {
    let text = format!("{SIM}[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[blocks.z]\ntype = \"zero_order_hold\"\nsample_time = \"5 m\"\n\n[connections]\ns = [\"c.out -> z.in\"]\n");
    expect_error("dim", &text, "\"5 m\"", &["expected time (s), found length (m)"]);
}

#[test]
fn bad_connection_endpoint() {
    let text = format!("{SIM}[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[blocks.g]\ntype = \"gain\"\nk = 2\n\n[connections]\ns = [\"c.out -> g.inn\"]\n");
    expect_error("endpoint", &text, "g.inn", &["has no input `inn`", "did you mean `in`?"]);
    let text = format!("{SIM}[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[connections]\ns = [\"c.out -> gg.in\"]\n");
    expect_error("endpoint2", &text, "gg.in", &["no block named `gg`"]);
}

#[test]
fn unconnected_input() {
    let text = format!("{SIM}[blocks.g]\ntype = \"gain\"\nk = 2\n");
    expect_error("unconnected", &text, "[blocks.g]", &["input `g.in` is not connected"]);
}

#[test]
fn unreadable_data_file() {
    let text = format!("{SIM}[blocks.f]\ntype = \"from_file\"\nfile = \"no_such.csv\"\n");
    expect_error("datafile", &text, "\"no_such.csv\"", &["no_such.csv"]);
}

/// The shipped drivelines' cycles of blocks (a driver reading the vehicle's speed and
/// braking it, a shift fork reading its sleeve's position and pushing it, a shift
/// controller reading the lagged engine torque and cutting the throttle) are no cycles of
/// signals: `blocksim check` shows no algebraic loop, and the blocks evaluated twice.
#[test]
fn block_cycles_without_signal_cycles_are_no_algebraic_loops() {
    for (model, twice) in [
        ("models/amt4_us06.toml", ["vehicle#2", "unit12/sync#2", "engine#2"]),
        ("models/truck14.toml", ["u12/sync#2", "red/sync#2", "engine#2"]),
    ] {
        let out = blocksim(&["check", common::model_path(model).to_str().unwrap()]);
        let text = stdout(&out);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(!text.contains("algebraic loop"), "{model}:\n{text}");
        let order = text.lines().find(|l| l.starts_with("evaluation order:")).expect("an evaluation order");
        for name in twice {
            assert!(order.contains(&format!(" {name} ")), "{model}: no {name} in {order}");
        }
    }
}

#[test]
fn algebraic_loop_is_shown_and_solved() {
    // y = c - k y through a sum and a gain: y = c / (1 + k) = 1 / 3.
    let text = format!(
        "{SIM}[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[blocks.s]\ntype = \"sum\"\nsigns = \"+-\"\n\n[blocks.g]\ntype = \"gain\"\nk = 2\n\n[connections]\nloop = [\"c.out -> s.in1\", \"s.out -> g.in\", \"g.out -> s.in2\"]\n"
    );
    let (_dir, path) = model("loop", &[("model.toml", &text)]);
    let out = blocksim(&["check", path.to_str().unwrap()]);
    let text_out = stdout(&out);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(text_out.contains("algebraic loop of") && text_out.contains("solved by Newton"), "{text_out}");
    let csv = path.with_extension("csv");
    let out = blocksim(&["run", path.to_str().unwrap(), "--csv", csv.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let data = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = data.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "s.out [1]").unwrap();
    for line in data.lines().skip(1) {
        let y: f64 = line.split(',').nth(col).unwrap().parse().unwrap();
        assert!((y - 1.0 / 3.0).abs() < 1e-12, "{line}");
    }
}

#[test]
fn include_cycle_is_rejected() {
    let a = format!("{SIM}[blocks.sub]\ntype = \"b.toml\"\n");
    let b = "[blocks.inner]\ntype = \"a.toml\"\n";
    let (_dir, path) = model("cycle", &[("a.toml", &a), ("b.toml", b)]);
    let out = blocksim(&["check", path.to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("include cycle: a.toml -> b.toml -> a.toml"), "{err}");
    assert!(err.contains(&format!("b.toml:{}", line_col(b, "\"a.toml\""))), "{err}");
}

#[test]
fn set_overrides_are_checked() {
    let text = format!(
        "{SIM}[parameters]\ngain = 2\nlen = \"1 m\"\n\n[blocks.c]\ntype = \"constant\"\nvalue = \"gain*len\"\n"
    );
    let (_dir, path) = model("set", &[("model.toml", &text)]);
    let p = path.to_str().unwrap();
    let out = blocksim(&["run", p, "--set", "gian=3", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("did you mean `gain`?"), "{}", stderr(&out));
    let out = blocksim(&["run", p, "--set", "len=2 s", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("length"), "{}", stderr(&out));
    let csv = path.with_extension("csv");
    let out = blocksim(&["run", p, "--set", "gain=3", "--set", "len=50 cm", "--csv", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.lines().nth(1).unwrap().ends_with(",1.5"), "{text}");
}

#[test]
fn integer_parameters_take_expressions_that_set_reaches() {
    let text = format!(
        "{SIM}[parameters]\nn = 3\n\n[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[blocks.m]\ntype = \"min\"\ninputs = \"n\"\n\n\
         [connections]\nx = [\"c.out -> m.in1, m.in2, m.in3\"]\n"
    );
    let (_dir, path) = model("integer_expr", &[("model.toml", &text)]);
    let p = path.to_str().unwrap();
    let out = blocksim(&["run", p, "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = blocksim(&["run", p, "--set", "n=2", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("in3"), "two inputs now: {}", stderr(&out));
    let out = blocksim(&["run", p, "--set", "n=2.5", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("must be a whole number") && err.contains(&format!("model.toml:{}", line_col(&text, "\"n\""))),
        "{err}"
    );
}

#[test]
fn bad_command_line_values() {
    let path = common::model_path("models/examples/oscillator.toml");
    let p = path.to_str().unwrap();
    let out = blocksim(&["run", p, "--solver", "dopri"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("did you mean `dopri5`?"), "{}", stderr(&out));
    let out = blocksim(&["run", p, "--stop-time", "-1 s"]);
    assert_eq!(out.status.code(), Some(2));
    let out = blocksim(&["run", p, "--solver", "rk4"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("needs a step"), "{}", stderr(&out));
    let out = blocksim(&["run", "no/such/model.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("cannot read model file"), "{}", stderr(&out));
}

#[test]
fn run_writes_csv_events_and_summary() {
    let path = common::model_path("models/examples/bouncing_ball.toml");
    let dir = common::Scratch::new("cli-ball");
    let csv = dir.join("ball.csv");
    let out =
        blocksim(&["run", path.to_str().unwrap(), "--csv", csv.to_str().unwrap(), "--events", "--stop-time", "2 s"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("events (1):"), "{text}");
    assert!(text.contains("ball") && text.contains("RHS evaluations") && text.contains("real-time factor"), "{text}");
    let data = std::fs::read_to_string(&csv).unwrap();
    assert!(data.starts_with("time [s],ball.height [m],ball.velocity [m/s],ball.bounces [1]\n"), "{data}");
}

#[test]
fn run_failure_keeps_samples_and_exits_1() {
    let path = common::model_path("models/examples/bouncing_ball.toml");
    let dir = common::Scratch::new("cli-zeno");
    let csv = dir.join("zeno.csv");
    let out =
        blocksim(&["run", path.to_str().unwrap(), "--csv", csv.to_str().unwrap(), "--stop-time", "20", "--quiet"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("chattering"), "{}", stderr(&out));
    let data = std::fs::read_to_string(&csv).unwrap();
    let last = data.lines().last().unwrap();
    assert!(last.starts_with("# error at t = 12.85"), "{last}");
}

#[test]
fn check_blocks_graph_and_compare() {
    let path = common::model_path("models/examples/sampled_pi.toml");
    let p = path.to_str().unwrap();
    let out = blocksim(&["check", p]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(
        text.contains("evaluation order:") && text.contains("plant") && text.contains("sampled every 0.001 s"),
        "{text}"
    );

    let out = blocksim(&["blocks"]);
    assert!(out.status.success());
    assert!(stdout(&out).contains("integrator") && stdout(&out).contains("equations"));
    let out = blocksim(&["blocks", "saturation"]);
    assert!(stdout(&out).contains("upper"), "{}", stdout(&out));
    let out = blocksim(&["blocks", "saturatoin"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("did you mean `saturation`?"));
    // One declaration: each port with its unit, stage and feedthrough, the flanges, the
    // zero crossings by name and direction, parameter bounds; never an internal port.
    let out = blocksim(&["blocks", "dry_clutch"]);
    let text = stdout(&out);
    for line in [
        "normal_force   force [N], feedthrough",
        "torque         torque [N*m], stage 1",
        "flange_b       driven side",
        "lock-up        w_a = w_b while locked",
        "breakaway      falling: locked: the static capacity falls below the transmitted torque",
        "mu_s           dimensionless [1]; >= 0; optional",
        "n              integer; >= 1; default 2",
    ] {
        assert!(text.contains(line), "missing `{line}` in:\n{text}");
    }
    assert!(!text.contains('@'), "{text}");

    let out = blocksim(&["graph", p, "--format", "dot"]);
    let dot = stdout(&out);
    assert!(dot.starts_with("digraph") && dot.contains("style = dashed"), "{dot}");

    let golden = common::repo_root().join("tests/golden/examples/sampled_pi.csv");
    let out = blocksim(&["compare", golden.to_str().unwrap(), golden.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stdout(&out));
    assert!(stdout(&out).contains("ok: every signal"));
}

#[test]
fn docs_block_reference_is_generated_from_the_code() {
    let out = blocksim(&["blocks", "--markdown"]);
    assert!(out.status.success());
    let committed = std::fs::read_to_string(common::repo_root().join("docs/blocks.md")).unwrap_or_default();
    assert!(
        stdout(&out) == committed,
        "docs/blocks.md is out of date: regenerate it with `cargo run -- blocks --markdown > docs/blocks.md`"
    );
}

#[test]
fn check_shows_the_rotational_network_and_its_degrees_of_freedom() {
    let path = common::model_path("tests/models/driveline/dct_shift.toml");
    let out = blocksim(&["check", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    for expected in [
        "rotational network:",
        "shaft 0: engine.flange",
        "coupling gear1 mesh: shaft 1 = 3 * shaft 3, engaged at start",
        "coupling clutch2 lock-up: shaft 0 = shaft 2, open at start",
        "degrees of freedom at start: 1",
        // Both clutches locked tie the DCT up: no freedom left.
        "    xx  0",
        "    ..  2",
    ] {
        assert!(text.contains(expected), "`{expected}` missing from:\n{text}");
    }
    // The engine's internal network ports are not listed as the blocks' ports.
    assert!(!text.contains("@flange"), "{text}");
}

#[test]
fn flange_connection_errors_point_at_the_flange() {
    let text = |connection: &str| {
        format!(
            "[simulation]\nstop_time = 1\n[blocks.j]\ntype = \"inertia\"\nJ = 1\n[blocks.g]\ntype = \"gain\"\nk = 1\n\
             [blocks.c]\ntype = \"constant\"\nvalue = 1\n[connections]\nc = [\"c.out -> g.in\", \"{connection}\"]\n"
        )
    };
    for (connection, message, help) in [
        ("j.flang -- j.flange_a", "block `j` (inertia) has no flange `flang`", "flange"),
        ("j.flange -- g.in", "block `g` (gain) has no flanges", "`--` links the flanges"),
        ("j.flange -- x.flange", "no block named `x`", ""),
        ("j.flange -> g.in", "block `j` (inertia) has no output `flange`", ""),
    ] {
        let (_dir, path) = model("flange_errors", &[("m.toml", &text(connection))]);
        let out = blocksim(&["check", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{connection}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains(message) && err.contains(help) && err.contains("m.toml:"), "{connection}:\n{err}");
    }
}

#[test]
fn an_input_driven_twice_is_an_error_at_the_second_connection() {
    let text = format!(
        "{SIM}[blocks.a]\ntype = \"constant\"\nvalue = 1\n\n[blocks.b]\ntype = \"constant\"\nvalue = 2\n\n\
         [blocks.g]\ntype = \"gain\"\nk = 1\n\n[connections]\ns = [\"a.out -> g.in\", \"b.out -> g.in\"]\n"
    );
    expect_error("twice", &text, "g.in\"]", &["input `g.in` is already driven", "use a `sum` block"]);
}

/// `blocksim ... | head` closes the pipe before blocksim has written everything: the
/// rest of the output goes nowhere, quietly (no panic, no backtrace), and the exit code
/// is still the command's own.
#[test]
fn a_closed_stdout_pipe_ends_quietly() {
    use std::io::BufRead;
    use std::process::Stdio;
    let ball = common::model_path("models/examples/bouncing_ball.toml");
    let m = ball.to_str().unwrap();
    let exe = env!("CARGO_BIN_EXE_blocksim");
    for (args, code) in [
        (&["blocks"][..], 0),
        (&["blocks", "--markdown"], 0),
        (&["check", m], 0),
        (&["graph", m], 0),
        (&["run", m, "--events", "--stop-time", "2 s"], 0),
        // A failed run still says why on standard error and exits 1.
        (&["run", m, "--events", "--stop-time", "20"], 1),
    ] {
        // The read end is closed before blocksim starts, so its first write fails.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = Command::new(exe).args(args).env("NO_COLOR", "1").stdout(writer).output().expect("run blocksim");
        let err = stderr(&out);
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{args:?}:\n{err}");
        assert_eq!(out.status.code(), Some(code), "{args:?}:\n{err}");
        if code == 1 {
            assert!(err.contains("chattering"), "{args:?}:\n{err}");
        }
    }
    // As `head -1` does: one line read, then the pipe closed while blocksim still writes
    // (the Markdown reference is larger than a pipe's buffer).
    let mut child = Command::new(exe)
        .args(["blocks", "--markdown"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run blocksim");
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    assert_eq!(first, "# blocksim block reference\n");
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

/// A bare number is SI, in a model file and on the command line alike; but where the
/// model writes the parameter in other units, `--set rate=30` most likely means those
/// units, so it is a warning that says what it is taken as and how to write the unit.
#[test]
fn a_bare_number_in_set_for_a_parameter_with_units_is_a_warning() {
    let text = format!(
        "{SIM}[parameters]\nrate = \"10 bar/s\"\nplain = 4\nlength = \"2 m\"\n\n[blocks.c]\ntype = \"constant\"\nvalue = \"rate\"\n\n\
         [blocks.d]\ntype = \"constant\"\nvalue = \"plain*length\"\n"
    );
    let (_dir, path) = model("bare_set", &[("model.toml", &text)]);
    let p = path.to_str().unwrap();
    let out = blocksim(&["check", p, "--set", "rate=30"]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    let warning = err.lines().find(|l| l.starts_with("warning:")).unwrap_or_else(|| panic!("no warning in:\n{err}"));
    assert!(warning.contains("--set rate=30") && warning.contains("`rate`") && warning.contains("30 Pa/s"), "{err}");
    assert!(err.contains("--set rate=\"30 bar/s\""), "{err}");
    // The same run also warns: the value is what a run uses.
    let out = blocksim(&["run", p, "--set", "rate=30", "--quiet"]);
    assert!(out.status.success() && stderr(&out).contains("30 Pa/s"), "{}", stderr(&out));
    // With a unit, or where the model itself writes a bare number or an SI unit, the
    // number means what it says.
    for set in ["rate=30 bar/s", "plain=5", "length=3"] {
        let out = blocksim(&["check", p, "--set", set]);
        assert!(out.status.success(), "{set}: {}", stderr(&out));
        assert!(!stderr(&out).contains("warning"), "{set}: {}", stderr(&out));
    }
}

/// A `--set` can make a value the model derives from it invalid: `--set
/// m_vehicle="1800 kg"` on amt4 makes `J_wheel = "J_w - m_vehicle * r_wheel^2"`
/// negative. The model file shows no mistake at the place the error points, so the
/// error says which `--set` the rejected value derives from, through which parameters,
/// across subsystem instances too, and in the evaluation of a parameter itself.
#[test]
fn an_invalid_value_derived_from_a_set_names_the_set_and_the_chain() {
    let amt4 = common::model_path("models/amt4.toml");
    let out = blocksim(&["check", amt4.to_str().unwrap(), "--set", "m_vehicle=1800 kg"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("amt4.toml:") && err.contains("parameter `J_wheel` of block `vehicle` must be >= 0, not -29"),
        "{err}"
    );
    assert!(
        err.contains("`J_wheel` = -29") && err.contains("derives from `m_vehicle`, set by --set m_vehicle=1800 kg"),
        "{err}"
    );
    // The error is about J_wheel: the block's other parameter from m_vehicle is fine.
    assert!(!err.contains("`m_vehicle` = 1800 kg is set by"), "{err}");

    let top = format!("{SIM}[parameters]\nm = \"1 kg\"\n\n[blocks.wheel]\ntype = \"wheel.toml\"\nmass = \"m\"\n");
    let wheel = "[parameters]\nmass = \"1 kg\"\nJ = \"0.5 kg*m^2 - mass * (0.5 m)^2\"\n\n\
                 [blocks.disc]\ntype = \"inertia\"\nJ = \"J\"\n";
    let (_dir, path) = model("derived_set", &[("model.toml", &top), ("wheel.toml", wheel)]);
    let p = path.to_str().unwrap();
    assert!(blocksim(&["check", p]).status.success());
    let out = blocksim(&["check", p, "--set", "m=3 kg"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("wheel.toml:") && err.contains("`J` of block `wheel/disc` must be > 0"), "{err}");
    assert!(
        err.contains("`wheel/J` = -0.25 kg*m^2 derives from `wheel/mass`, which derives from `m`, set by --set m=3 kg"),
        "{err}"
    );

    let text = format!(
        "{SIM}[parameters]\nn = 3\nratio = \"3 / (n - 2)\"\n\n[blocks.c]\ntype = \"constant\"\nvalue = \"ratio\"\n"
    );
    let (_dir, path) = model("derived_set_eval", &[("model.toml", &text)]);
    let out = blocksim(&["check", path.to_str().unwrap(), "--set", "n=2"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("division by zero") && err.contains("`n` = 2 is set by --set n=2"), "{err}");
}

/// `check` starts the model as a run does: a model whose run fails at its start time
/// (an algebraic loop or algebraic equation without a solution, a NaN at t = 0) fails
/// the check with the run's own error line and exit code, where it used to print "ok".
/// A model that fails later, or none at all, is listed as before.
#[test]
fn check_reports_what_a_run_reports_at_its_start() {
    let nan = format!(
        "{SIM}[blocks.root]\ntype = \"equations\"\nstates = {{ x = -1.0 }}\nderivatives = {{ x = \"1\" }}\n\
         outputs = {{ y = \"sqrt(x)\" }}\n"
    );
    let (_nan_dir, nan) = model("check_nan_at_start", &[("model.toml", &nan)]);
    let faults = common::model_path("tests/models/faults");
    let failing = [faults.join("newton_divergence.toml"), faults.join("newton_dae.toml"), nan];
    for path in &failing {
        let p = path.to_str().unwrap();
        let run = blocksim(&["run", p, "--quiet"]);
        let run_error = stderr(&run).lines().find(|l| l.starts_with("error:")).map(str::to_string);
        let run_error = run_error.unwrap_or_else(|| panic!("{p}: no error from run:\n{}", stderr(&run)));
        assert!(run_error.contains("at t = 0 s"), "{p}: {run_error}");
        let check = blocksim(&["check", p]);
        let err = stderr(&check);
        assert_eq!(check.status.code(), run.status.code(), "{p}: {err}");
        assert_eq!(check.status.code(), Some(1), "{p}: {err}");
        assert!(err.lines().any(|l| l == run_error), "{p}: expected `{run_error}` in:\n{err}");
        assert!(!stdout(&check).contains("ok"), "{p}: {}", stdout(&check));
    }
    let nan_error = stderr(&blocksim(&["check", failing[2].to_str().unwrap()]));
    assert!(nan_error.contains("output `root.y` is NaN"), "{nan_error}");
    // Fails at t = 1 s, not at the start; and a model without faults.
    for later in [faults.join("nan_output.toml"), common::model_path("models/examples/oscillator.toml")] {
        let check = blocksim(&["check", later.to_str().unwrap()]);
        assert!(check.status.success(), "{}", stderr(&check));
        assert!(stdout(&check).ends_with("ok\n"), "{}", stdout(&check));
    }
}

/// `blocksim graph` draws a diagram one can read: amt4 (37 blocks, three subsystem
/// instances; its signal graph through Graphviz was 32,767 x 231 px) fits one 4K screen at
/// 100 % zoom, with every block and every instance's frame in it.
#[test]
fn graph_draws_a_readable_svg_diagram() {
    let model = common::model_path("models/amt4.toml");
    let m = model.to_str().unwrap();
    let out = blocksim(&["graph", m]);
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = stdout(&out);
    let root = svg.lines().find(|l| l.starts_with("<svg")).expect("an <svg> element");
    let attr = |name: &str| -> f64 {
        let start = root.find(&format!(" {name}=\"")).unwrap_or_else(|| panic!("no {name} in {root}")) + name.len() + 3;
        root[start..].split('"').next().unwrap().parse().unwrap()
    };
    let (width, height) = (attr("width"), attr("height"));
    assert!(width <= 3840.0 && height <= 2160.0, "{width} x {height} px");

    let flat = blocksim_engine::model::load_model(&model, &[]).unwrap();
    assert_eq!(svg.matches("class=\"block\"").count(), flat.blocks.len());
    for block in &flat.blocks {
        assert!(svg.contains(&format!("data-block=\"{}\"", block.name)), "{} is missing", block.name);
    }
    for instance in ["unit12", "unit34", "actuation"] {
        assert!(svg.contains(&format!("data-subsystem=\"{instance}\"")), "{instance}'s frame is missing");
    }
    assert!(svg.contains("class=\"mechanical\"") && svg.contains("class=\"signal\""));

    // To a file, the same drawing.
    let dir = common::Scratch::new("cli-graph");
    let file = dir.join("amt4.svg");
    let out = blocksim(&["graph", m, "-o", file.to_str().unwrap()]);
    assert!(out.status.success() && stdout(&out).is_empty(), "{}", stderr(&out));
    assert_eq!(std::fs::read_to_string(&file).unwrap().trim_end(), svg.trim_end());
    let out = blocksim(&["graph", m, "-o", dir.join("no/such/dir.svg").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("cannot write"), "{}", stderr(&out));
}

/// `run --help` names every solver method there is (it once named 3 of 8), each of which
/// `--solver` accepts.
#[test]
fn run_help_names_every_solver() {
    let out = blocksim(&["run", "--help"]);
    let help = stdout(&out);
    let ball = common::model_path("models/examples/bouncing_ball.toml");
    for method in blocksim_solvers::Method::ALL {
        assert!(help.contains(method.name()), "{} is missing from:\n{help}", method.name());
        let mut args =
            vec!["run", ball.to_str().unwrap(), "--solver", method.name(), "--stop-time", "0.1 s", "--quiet"];
        if method.is_fixed_step() {
            args.extend(["--step", "1 ms"]);
        }
        let out = blocksim(&args);
        assert!(out.status.success(), "{}: {}", method.name(), stderr(&out));
    }
}

/// An expression error behind an escape and a multi-byte character: the error's place,
/// counted inside the string as if it had no escapes, falls inside the character. It is
/// reported on the string's line; it once panicked ("byte index is not a char boundary").
#[test]
fn an_error_inside_an_escaped_string_with_wide_characters_is_reported() {
    let text = format!("{SIM}[parameters]\na = \"\\t\u{a0}== 2\"\n");
    let (_dir, path) = model("escaped", &[("model.toml", &text)]);
    let out = blocksim(&["check", path.to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("model.toml:5:"), "{err}");
}

/// A parameter or an `equations` variable named after a built-in constant would be
/// defined and never read (`2 * pi` is 6.28 whatever `pi` is set to): both are errors.
#[test]
fn names_of_built_in_constants_are_refused() {
    let text = format!("{SIM}[parameters]\npi = 3\nr = \"2 * pi\"\n");
    expect_error("param_pi", &text, "pi = 3", &["built-in constant", "choose another name"]);
    let text = format!(
        "{SIM}[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[blocks.e]\ntype = \"equations\"\ninputs = [\"inf\"]\noutputs = {{ y = \"2 * inf\" }}\n\n[connections]\ns = [\"c.out -> e.inf\"]\n"
    );
    expect_error("eq_inf", &text, "\"inf\"]", &["built in"]);
}

/// `--events-json` writes one JSON object per event, typed: the clutch of clutch_lockup
/// locks at the closed-form 0.36 s on the zero crossing of its slip, from slipping to
/// locked, and breaks away on its `breakaway` crossing; the last line says how the run
/// ended.
#[test]
fn events_json_writes_typed_events() {
    let model = common::model_path("models/validation/clutch_lockup.toml");
    let dir = common::Scratch::new("cli-events");
    let file = dir.join("events.jsonl");
    let out = blocksim(&["run", model.to_str().unwrap(), "--events-json", file.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&file).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).expect("a JSON line")).collect();
    let clutch = |crossing: &str| {
        lines
            .iter()
            .find(|e| e["block"] == "clutch" && e["zero_crossing"] == crossing)
            .unwrap_or_else(|| panic!("no {crossing} event in:\n{text}"))
    };
    let lock_up = clutch("slip");
    assert_eq!(lock_up["cause"], "zero_crossing");
    assert_eq!(lock_up["direction"], "falling");
    assert_eq!(lock_up["mode_after"], "locked");
    assert!(lock_up["mode_before"].as_str().unwrap().starts_with("slipping"));
    assert!((lock_up["t"].as_f64().unwrap() - 0.36).abs() < 1e-9, "{lock_up}");
    let breakaway = clutch("breakaway");
    assert_eq!(breakaway["mode_before"], "locked");
    assert!(breakaway["mode_after"].as_str().unwrap().starts_with("slipping"));
    assert_eq!(lines.last().unwrap()["end"], "completed");
}

/// A signal connected to a flange is told it is a flange (it once suggested the engine's
/// internal port `@flange.w`, which the parser then rejects); no suggestion names an
/// internal port.
#[test]
fn a_signal_to_a_flange_is_told_what_a_flange_takes() {
    let text = format!(
        "{SIM}[blocks.j]\ntype = \"inertia\"\nJ = \"1 kg*m^2\"\n\n[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[connections]\ns = [\"c.out -> j.flange\"]\n"
    );
    expect_error("signal_to_flange", &text, "j.flange\"]", &["is a flange of `j`", "--", "speed_sensor"]);
    let (_dir, path) = model("signal_to_flange_at", &[("model.toml", &text)]);
    let err = stderr(&blocksim(&["check", path.to_str().unwrap()]));
    assert!(!err.contains('@'), "{err}");
}

#[test]
fn compare_judges_in_time_and_value_tubes_and_names_the_first_divergence() {
    // The clutch of clutch_lockup with 0.05 % more normal force locks a little earlier: a
    // row-by-row comparison sees the jump of its torque at lock-up, the tubes do not.
    let dir = common::Scratch::new("cli-compare");
    let model = common::model_path("models/validation/clutch_lockup.toml");
    let (base, nudged, far) = (dir.join("base.csv"), dir.join("nudged.csv"), dir.join("far.csv"));
    for (csv, force) in [(&base, "2000 N"), (&nudged, "2001 N"), (&far, "2400 N")] {
        let set = format!("F0={force}");
        let out = blocksim(&["run", model.to_str().unwrap(), "--set", &set, "--csv", csv.to_str().unwrap(), "--quiet"]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let (base, nudged, far) = (base.to_str().unwrap(), nudged.to_str().unwrap(), far.to_str().unwrap());

    let out = blocksim(&["compare", base, nudged]);
    assert!(out.status.success(), "{}", stdout(&out));
    assert!(stdout(&out).contains("ok: every signal within tubes of tolerance 0.002"), "{}", stdout(&out));
    let by_row = blocksim(&["compare", base, nudged, "--by-row"]);
    assert_eq!(by_row.status.code(), Some(1), "row by row the moved lock-up fails: {}", stdout(&by_row));

    let out = blocksim(&["compare", base, far]);
    assert_eq!(out.status.code(), Some(1), "{}", stdout(&out));
    let text = stdout(&out);
    assert!(text.contains("FAIL") && text.contains("the runs diverge first at t = "), "{text}");

    let out = blocksim(&["compare", base, nudged, "--tolerance", "-1"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

/// A MATLAB v4 file's matrices by name: (type, rows, columns, raw values), read as the
/// format's definition says (five little-endian int32s, the NUL-terminated name, the
/// values column by column).
fn mat_v4(bytes: &[u8]) -> std::collections::BTreeMap<String, (i32, usize, usize, Vec<u8>)> {
    let mut matrices = std::collections::BTreeMap::new();
    let mut at = 0;
    let int = |at: usize| i32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    while at < bytes.len() {
        let (kind, rows, columns, imaginary, name_len) =
            (int(at), int(at + 4) as usize, int(at + 8) as usize, int(at + 12), int(at + 16) as usize);
        assert_eq!(imaginary, 0);
        let name = String::from_utf8(bytes[at + 20..at + 20 + name_len - 1].to_vec()).unwrap();
        let size = match kind {
            0 => 8,
            20 => 4,
            51 => 1,
            other => panic!("type {other}"),
        };
        let start = at + 20 + name_len;
        let end = start + rows * columns * size;
        matrices.insert(name, (kind, rows, columns, bytes[start..end].to_vec()));
        at = end;
    }
    matrices
}

/// Runs tests/models/kpis/closed_forms.toml writing its CSV and the file `flag` writes
/// (`--mat`, `--parquet`) named `file`; their directory (the files last as long as it)
/// and their paths.
fn closed_forms_with(flag: &str, file: &str) -> (common::Scratch, PathBuf, PathBuf) {
    let dir = common::Scratch::new(&format!("cli-{}", &flag[2..]));
    let (written, csv) = (dir.join(file), dir.join("run.csv"));
    let model = common::model_path("tests/models/kpis/closed_forms.toml");
    let (m, w, c) = (model.to_str().unwrap(), written.to_str().unwrap(), csv.to_str().unwrap());
    let o = blocksim(&["run", m, "--quiet", flag, w, "--csv", c]);
    assert!(o.status.success(), "{}", stderr(&o));
    (dir, written, csv)
}

#[test]
fn mat_files_hold_the_csv_s_values_in_dymola_s_result_layout() {
    let (_dir, mat, csv) = closed_forms_with("--mat", "run.mat");
    let m = mat_v4(&std::fs::read(&mat).unwrap());
    assert_eq!(m.keys().collect::<Vec<_>>(), ["Aclass", "dataInfo", "data_1", "data_2", "description", "name"]);
    // binTrans: one name per column of the char matrix.
    let (_, width, count, chars) = &m["name"];
    let names: Vec<String> = (0..*count)
        .map(|j| String::from_utf8(chars[j * width..(j + 1) * width].to_vec()).unwrap().trim().to_string())
        .collect();
    let table = std::fs::read_to_string(&csv).unwrap();
    let mut lines = table.lines();
    let header: Vec<String> =
        lines.next().unwrap().split(',').map(|h| h.split(" [").next().unwrap().to_string()).collect();
    assert_eq!(names, header, "the same signals, time first");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let (kind, variables, times, data) = &m["data_2"];
    assert_eq!((*kind, *variables, *times), (0, names.len(), rows.len()));
    for (t, row) in rows.iter().enumerate() {
        for (k, &v) in row.iter().enumerate() {
            let at = (t * variables + k) * 8;
            assert_eq!(f64::from_le_bytes(data[at..at + 8].try_into().unwrap()), v, "{} at row {t}", names[k]);
        }
    }
    // dataInfo: time the abscissa, every signal a trajectory in data_2's next row.
    let (_, four, columns, info) = &m["dataInfo"];
    let info: Vec<i32> = info.chunks(4).map(|c| i32::from_le_bytes(c.try_into().unwrap())).collect();
    assert_eq!((*four, *columns), (4, names.len()));
    assert_eq!(&info[..8], &[0, 1, 0, -1, 2, 2, 0, -1]);
    // scipy reads it too (CI installs it; elsewhere without it, say so).
    let check = format!(
        "import scipy.io; m = scipy.io.loadmat({:?}); assert m['data_2'].shape == ({}, {}), m['data_2'].shape",
        mat.display().to_string(),
        names.len(),
        rows.len()
    );
    if common::python_has("scipy") {
        let o = Command::new("python3").args(["-c", &check]).output().unwrap();
        assert!(o.status.success(), "scipy.io.loadmat: {}", stderr(&o));
    }
}

#[test]
fn parquet_files_hold_the_csv_s_columns_and_values_for_pyarrow() {
    let (_dir, parquet, csv) = closed_forms_with("--parquet", "run.parquet");
    common::assert_parquet_matches_csv(&parquet, &csv, "assert meta[b'blocksim.run_end'] == b'ok', meta");
}

#[test]
fn display_units_signal_selection_and_decimation_shape_the_files() {
    let base = std::fs::read_to_string(common::model_path("tests/models/kpis/closed_forms.toml")).unwrap();
    let with_units = |units: &str| {
        base.replace("output = { step = \"1 ms\" }", &format!("output = {{ step = \"1 ms\", units = {{ {units} }} }}"))
    };
    let dir = common::Scratch::new("cli-units");
    let (path, csv) = (dir.join("m.toml"), dir.join("m.csv"));
    std::fs::write(&path, with_units("\"linear.w\" = \"rpm\", \"quad*.w\" = \"rev/s\"")).unwrap();
    let o = blocksim(&[
        "run",
        path.to_str().unwrap(),
        "--quiet",
        "--csv",
        csv.to_str().unwrap(),
        "--signals",
        "*.w",
        "--decimate",
        "100",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = std::fs::read_to_string(&csv).unwrap();
    let mut lines = table.lines();
    assert_eq!(lines.next().unwrap(), "time [s],linear.w [rpm],quadratic.w [rev/s]");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    // Every 100th row of the 1 ms grid (0, 0.1, ..., 4 s), and the second row at each of
    // the two steps' instants (1 s and 3 s: the values just after).
    assert_eq!(rows.len(), 41 + 2, "{:?}", rows.iter().map(|r| r[0]).collect::<Vec<_>>());
    let last = rows.last().unwrap();
    // w = 3 t rad/s and t^2 rad/s at 4 s: 12 rad/s = 114.59 rpm, 16 rad/s = 2.546 rev/s.
    assert_eq!(last[0], 4.0);
    assert!((last[1] - 12.0 * 60.0 / (2.0 * std::f64::consts::PI)).abs() < 1e-9, "{}", last[1]);
    assert!((last[2] - 16.0 / (2.0 * std::f64::consts::PI)).abs() < 1e-9, "{}", last[2]);
    // A unit of another dimension, and a pattern that matches nothing: errors at the place.
    std::fs::write(&path, with_units("\"linear.w\" = \"bar\"")).unwrap();
    let o = blocksim(&["run", path.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("`bar` is a unit of pressure, but `linear.w` is angular speed (rad/s)"),
        "{}",
        stderr(&o)
    );
    std::fs::write(&path, with_units("\"linear.ww\" = \"rpm\"")).unwrap();
    let o = blocksim(&["run", path.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("display unit for `linear.ww`: no logged signal matches")
            && stderr(&o).contains("linear.w")
    );
}
