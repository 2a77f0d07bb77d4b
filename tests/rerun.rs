//! The Rerun output as a user meets it: recordings written by `blocksim run --rrd` are
//! read back by an independent reader (the Python rerun-sdk of the same version, and the
//! `rerun` CLI's `rrd verify`) and must match the CSV of the same run sample for sample;
//! runs stream over gRPC to a Rerun server on loopback; a lost or missing viewer costs a
//! warning, never data; the real viewer renders a recording headless.
//!
//! Tests that need the `rerun` CLI or the Python SDK (`pip install rerun-sdk==0.36.3`,
//! done by .ci/run) are ignored when they are missing, except in CI (`CI=true`), where a
//! missing viewer is a failure. Whether the viewer is there is known only at run time,
//! and the built-in harness can only ignore a test at compile time (`#[ignore]`): a test
//! that returned early counted as passed, and the summary said nothing of the skip. So
//! this file has its own harness (libtest-mimic, `harness = false` in Cargo.toml), whose
//! tests can end as ignored at run time, with the reason on the test's line.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use libtest_mimic::{Arguments, Trial};

fn main() {
    libtest_mimic::run(&Arguments::from_args(), trials()).exit()
}

#[cfg(feature = "rerun")]
use with_rerun::trials;

#[cfg(not(feature = "rerun"))]
fn trials() -> Vec<Trial> {
    vec![plain("rerun_flags_say_the_build_lacks_rerun", rerun_flags_say_the_build_lacks_rerun)]
}

/// A test that needs nothing but blocksim; it fails by panicking, as a `#[test]` does.
fn plain(name: &'static str, test: fn()) -> Trial {
    Trial::test(name, move || {
        test();
        Ok(())
    })
}

fn blocksim(args: &[&str]) -> Output {
    blocksim_env(args, &[])
}

fn blocksim_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_blocksim"));
    cmd.args(args).env("NO_COLOR", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run blocksim")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[cfg(not(feature = "rerun"))]
fn rerun_flags_say_the_build_lacks_rerun() {
    let model = common::model_path("models/examples/oscillator.toml");
    let out = blocksim(&["run", s(&model), "--rrd", "x.rrd", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("built without Rerun support"), "{}", stderr(&out));
}

#[cfg(feature = "rerun")]
mod with_rerun {
    use super::*;
    use std::collections::BTreeMap;
    use std::net::{TcpListener, TcpStream};
    use std::path::PathBuf;
    use std::process::{Child, Stdio};
    use std::time::{Duration, Instant};

    use blocksim_viz::{read_csv, CsvTable, RERUN_VERSION};
    use libtest_mimic::{Completion, Failed};

    fn in_ci() -> bool {
        std::env::var("CI").is_ok_and(|v| v == "true")
    }

    fn stdout(o: &Output) -> String {
        String::from_utf8_lossy(&o.stdout).into_owned()
    }

    /// A fresh directory for one test, removed at its end.
    fn scratch(test: &str) -> common::Scratch {
        common::Scratch::new(&format!("rerun-{test}"))
    }

    /// The tests that start rerun processes run one at a time: the headless viewer renders
    /// on a software Vulkan driver that takes every core, and a server shutting down
    /// beside it (flushing its recording) was seen to take over 10 s.
    fn one_rerun_process_at_a_time() -> std::sync::MutexGuard<'static, ()> {
        static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
        LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// `Err` with what is missing unless the `rerun` CLI and the Python SDK of our
    /// version are installed.
    fn viewer_missing() -> Result<(), String> {
        let cli = Command::new("rerun").arg("--version").output();
        let cli_ok =
            matches!(&cli, Ok(o) if o.status.success() && String::from_utf8_lossy(&o.stdout).contains(RERUN_VERSION));
        let py =
            Command::new("python3").args(["-c", "import rerun, sys; sys.stdout.write(rerun.__version__)"]).output();
        let py_ok =
            matches!(&py, Ok(o) if o.status.success() && String::from_utf8_lossy(&o.stdout).trim() == RERUN_VERSION);
        if cli_ok && py_ok {
            return Ok(());
        }
        Err(format!(
            "needs the `rerun` CLI and Python rerun-sdk {RERUN_VERSION} (cli found: {cli_ok}, python module found: {py_ok}); install them with `pip install rerun-sdk=={RERUN_VERSION}`"
        ))
    }

    /// A test that needs the viewer. Without one it is ignored, at run time, so that the
    /// summary counts it as ignored rather than passed; in CI, which installs the viewer,
    /// a missing one fails it.
    fn with_viewer(name: &'static str, test: fn() -> Completion) -> Trial {
        Trial::ignorable_test(name, move || match viewer_missing() {
            Ok(()) => Ok(test()),
            Err(what) if in_ci() => Err(Failed::from(format!("{what} (.ci/run installs them)"))),
            Err(what) => Ok(Completion::ignored_with(what)),
        })
    }

    /// Every test of this file.
    pub fn trials() -> Vec<Trial> {
        vec![
            with_viewer("recording_matches_the_csv_of_the_same_run", recording_matches_the_csv_of_the_same_run),
            with_viewer("the_blueprint_groups_views_as_the_model_says", the_blueprint_groups_views_as_the_model_says),
            with_viewer("a_failed_run_keeps_its_samples_and_says_why", a_failed_run_keeps_its_samples_and_says_why),
            with_viewer("streams_over_grpc_to_a_server_on_loopback", streams_over_grpc_to_a_server_on_loopback),
            with_viewer(
                "a_viewer_lost_mid_run_costs_one_warning_and_no_data",
                a_viewer_lost_mid_run_costs_one_warning_and_no_data,
            ),
            with_viewer(
                "rerun_spawns_the_viewer_on_path_and_streams_to_it",
                rerun_spawns_the_viewer_on_path_and_streams_to_it,
            ),
            with_viewer("the_viewer_renders_a_recording_headless", the_viewer_renders_a_recording_headless),
            plain(
                "an_unreachable_viewer_is_a_warning_and_the_run_goes_on",
                an_unreachable_viewer_is_a_warning_and_the_run_goes_on,
            ),
            plain("bad_rerun_arguments_are_usage_errors", bad_rerun_arguments_are_usage_errors),
            plain(
                "rerun_without_a_viewer_says_how_to_install_one_and_finishes",
                rerun_without_a_viewer_says_how_to_install_one_and_finishes,
            ),
        ]
    }

    /// The viewer binary itself. The `rerun` on PATH that pip installs is a Python wrapper
    /// that runs it as a child, and a signal to the wrapper would not reach the server.
    fn rerun_exe() -> PathBuf {
        let find = "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))";
        let out = Command::new("python3").args(["-c", find]).output();
        match out {
            Ok(o) if o.status.success() => {
                let p = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
                if p.is_file() {
                    return p;
                }
                PathBuf::from("rerun")
            }
            _ => PathBuf::from("rerun"),
        }
    }

    /// What the Python reader found in a recording.
    #[derive(Default, Debug)]
    struct Recording {
        recordings: Vec<String>,
        blueprints: usize,
        names: BTreeMap<String, String>,
        /// entity -> (time ns, value), in logged order.
        scalars: BTreeMap<String, Vec<(i64, f64)>>,
        /// (entity, time ns, level, text), in logged order.
        events: Vec<(String, i64, String, String)>,
        timelines: Vec<String>,
        /// Blueprint views: name -> (class, queries).
        views: BTreeMap<String, (String, Vec<String>)>,
    }

    fn read_rrd(path: &Path) -> Recording {
        let script = common::repo_root().join("tests/support/rrd_dump.py");
        let out = Command::new("python3").arg(&script).arg(path).output().expect("python3");
        assert!(out.status.success(), "reading {} failed:\n{}", path.display(), stderr(&out));
        let mut rec = Recording::default();
        for line in stdout(&out).lines() {
            let f: Vec<&str> = line.split('\t').collect();
            match f[0] {
                "R" => rec.recordings.push(f[1].to_string()),
                "B" => rec.blueprints = f[1].parse().unwrap(),
                "N" => {
                    rec.names.insert(f[1].to_string(), f[2].to_string());
                }
                "S" => {
                    if !rec.timelines.iter().any(|t| t == f[2]) {
                        rec.timelines.push(f[2].to_string());
                    }
                    rec.scalars
                        .entry(f[1].to_string())
                        .or_default()
                        .push((f[3].parse().unwrap(), f[4].parse().unwrap()));
                }
                "V" => {
                    let queries = f[3].split(';').filter(|q| !q.is_empty()).map(str::to_string).collect();
                    rec.views.insert(f[1].to_string(), (f[2].to_string(), queries));
                }
                "E" => rec.events.push((f[1].to_string(), f[3].parse().unwrap(), f[4].to_string(), f[5].to_string())),
                _ => {}
            }
        }
        rec
    }

    /// Every CSV signal is a series at `/<block>/<port>` on `sim_time` with the CSV's
    /// name, times (to the nanosecond) and values (exactly); nothing else is logged.
    fn assert_matches_csv(rec: &Recording, csv: &CsvTable) {
        assert_eq!(rec.timelines, vec!["sim_time".to_string()]);
        assert_eq!(
            rec.scalars.len(),
            csv.columns.len(),
            "series {:?} vs columns {:?}",
            rec.scalars.keys(),
            csv.columns
        );
        for (c, header) in csv.columns.iter().enumerate() {
            let name = header.split(" [").next().unwrap();
            let (block, port) = name.rsplit_once('.').unwrap();
            let entity = format!("/{block}/{port}");
            assert_eq!(rec.names.get(&entity), Some(header), "series name of {entity}");
            let series = rec.scalars.get(&entity).unwrap_or_else(|| panic!("no series {entity}"));
            assert_eq!(series.len(), csv.times.len(), "{entity}: rows");
            for (k, (t_ns, v)) in series.iter().enumerate() {
                assert_eq!(*t_ns, (csv.times[k] * 1e9).round() as i64, "{entity}: time of row {k}");
                let want = csv.data[c][k];
                assert!(*v == want || (v.is_nan() && want.is_nan()), "{entity} row {k}: {v} vs {want}");
            }
        }
    }

    /// The `--events` lines of a run: (time s, block, message).
    fn printed_events(text: &str) -> Vec<(f64, String, String)> {
        text.lines()
            .filter_map(|l| l.trim_start().strip_prefix("t = "))
            .map(|rest| {
                let mut it = rest.split_whitespace();
                let t: f64 = it.next().unwrap().parse().unwrap();
                let block = it.next().unwrap().to_string();
                let message = it.collect::<Vec<_>>().join(" ");
                (t, block, message)
            })
            .collect()
    }

    fn assert_events_match(rec: &Recording, printed: &[(f64, String, String)]) {
        let logged: Vec<_> = rec.events.iter().filter(|e| e.0 != "/events").collect();
        assert_eq!(logged.len(), printed.len(), "events: {logged:?} vs {printed:?}");
        for ((entity, t_ns, level, text), (t, block, message)) in logged.iter().zip(printed) {
            assert_eq!(entity, &format!("/events/{block}"));
            assert!((*t_ns as f64 - t * 1e9).abs() <= 1.0, "event time {t_ns} ns vs {t} s");
            assert_eq!(level, "INFO");
            assert_eq!(text.split_whitespace().collect::<Vec<_>>().join(" "), *message);
        }
    }

    fn rrd_verify(path: &Path) {
        let out = Command::new(rerun_exe()).args(["rrd", "verify"]).arg(path).output().expect("rerun rrd verify");
        assert!(out.status.success(), "rerun rrd verify {}:\n{}{}", path.display(), stdout(&out), stderr(&out));
    }

    fn free_port() -> u16 {
        TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
    }

    fn wait_listening(port: u16, child: &mut Child) {
        let start = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            if let Ok(Some(status)) = child.try_wait() {
                panic!("rerun exited early: {status}");
            }
            assert!(start.elapsed() < Duration::from_secs(30), "rerun did not listen on {port}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// A Rerun gRPC server on loopback that saves whatever it receives to `save`.
    struct Server {
        child: Child,
        port: u16,
        save: PathBuf,
    }

    impl Server {
        fn start(save: &Path) -> Server {
            let port = free_port();
            let mut child = Command::new(rerun_exe())
                .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save", s(save)])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("start rerun");
            wait_listening(port, &mut child);
            Server { child, port, save: save.to_path_buf() }
        }

        fn url(&self) -> String {
            format!("rerun+http://127.0.0.1:{}/proxy", self.port)
        }

        /// Stop it the way Ctrl-C does, once it has written what it received.
        fn stop(mut self) {
            wait_until_saved(&self.save);
            interrupt(&mut self.child);
        }
    }

    impl Drop for Server {
        fn drop(&mut self) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }

    /// A saving server writes each message as it takes it from its queue, and Ctrl-C
    /// ends it on the spot: messages still queued are lost. Stopped as soon as the run
    /// returned, 4 servers in 10 lost the last messages (the batched series names, or
    /// more); 1.5 s later, none in 12. The sender's flush only says the server has them,
    /// so wait until the file stops growing.
    fn wait_until_saved(path: &Path) {
        let size = || std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let start = Instant::now();
        let (mut last, mut unchanged_since) = (size(), Instant::now());
        while unchanged_since.elapsed() < SAVE_SETTLED && start.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(50));
            let now = size();
            if now != last {
                (last, unchanged_since) = (now, Instant::now());
            }
        }
    }

    /// How long a saving server's file must stay the same size to count as written.
    const SAVE_SETTLED: Duration = Duration::from_secs(1);

    fn interrupt(child: &mut Child) {
        let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = child.kill();
        let _ = child.wait();
    }

    fn recording_matches_the_csv_of_the_same_run() -> Completion {
        let _serial = one_rerun_process_at_a_time();
        let dir = scratch("match");
        for model in ["oscillator", "bouncing_ball"] {
            let path = common::model_path(&format!("models/examples/{model}.toml"));
            let (rrd, csv) = (dir.join(format!("{model}.rrd")), dir.join(format!("{model}.csv")));
            let out = blocksim(&["run", s(&path), "--rrd", s(&rrd), "--csv", s(&csv), "--events"]);
            assert!(out.status.success(), "{}", stderr(&out));
            assert!(stdout(&out).contains(&format!("recording written to {}", rrd.display())), "{}", stdout(&out));
            rrd_verify(&rrd);
            let rec = read_rrd(&rrd);
            assert_eq!(rec.recordings, vec![format!("blocksim_{model}")]);
            assert_eq!(rec.blueprints, 1, "a blueprint travels with the recording");
            let table = read_csv(&csv).unwrap();
            assert_matches_csv(&rec, &table);
            let printed = printed_events(&stdout(&out));
            if model == "bouncing_ball" {
                assert!(printed.len() >= 5, "{printed:?}");
            }
            assert_events_match(&rec, &printed);
        }
        Completion::Completed
    }

    /// The bouncing ball with its signals grouped by the model file.
    fn grouped_ball(dir: &Path) -> PathBuf {
        let text = std::fs::read_to_string(common::model_path("models/examples/bouncing_ball.toml")).unwrap();
        let plain = "output = { step = \"10 ms\" }";
        assert!(text.contains(plain), "the example's output line changed");
        let grouped = text.replace(
            plain,
            "output = { step = \"10 ms\", groups = { height = [\"ball.height\"], velocity = [\"ball.velocity\"], modes = [\"ball.bounces\"] } }",
        );
        let path = dir.join("bouncing_ball.toml");
        std::fs::write(&path, grouped).unwrap();
        path
    }

    fn the_blueprint_groups_views_as_the_model_says() -> Completion {
        let _serial = one_rerun_process_at_a_time();
        let dir = scratch("groups");
        let rrd = dir.join("ball.rrd");
        let out = blocksim(&["run", s(&grouped_ball(&dir)), "--rrd", s(&rrd), "--quiet"]);
        assert!(out.status.success(), "{}", stderr(&out));
        let rec = read_rrd(&rrd);
        let view = |class: &str, queries: &[&str]| (class.to_string(), queries.iter().map(|q| q.to_string()).collect());
        let expected: BTreeMap<String, (String, Vec<String>)> = [
            ("height".to_string(), view("TimeSeries", &["+ /ball/height"])),
            ("velocity".to_string(), view("TimeSeries", &["+ /ball/velocity"])),
            ("modes".to_string(), view("TimeSeries", &["+ /ball/bounces"])),
            ("events".to_string(), view("TextLog", &["+ /events/**"])),
        ]
        .into_iter()
        .collect();
        assert_eq!(rec.views, expected);
        // Without groups, one view per kind of quantity (the ball's outputs declare their
        // units: a length, a speed, a pure number).
        let plain = dir.join("plain.rrd");
        let model = common::model_path("models/examples/bouncing_ball.toml");
        assert!(blocksim(&["run", s(&model), "--rrd", s(&plain), "--quiet"]).status.success());
        let views = read_rrd(&plain).views;
        assert_eq!(views.keys().collect::<Vec<_>>(), ["events", "positions", "signals", "speeds"]);
        assert_eq!(views["positions"].1, ["+ /ball/height"]);
        assert_eq!(views["speeds"].1, ["+ /ball/velocity"]);
        assert_eq!(views["signals"].1, ["+ /ball/bounces"]);
        Completion::Completed
    }

    fn a_failed_run_keeps_its_samples_and_says_why() -> Completion {
        let _serial = one_rerun_process_at_a_time();
        let dir = scratch("failed");
        let path = common::model_path("models/examples/bouncing_ball.toml");
        let (rrd, csv) = (dir.join("zeno.rrd"), dir.join("zeno.csv"));
        let out = blocksim(&["run", s(&path), "--rrd", s(&rrd), "--csv", s(&csv), "--stop-time", "20", "--events"]);
        assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
        rrd_verify(&rrd);
        let rec = read_rrd(&rrd);
        assert_matches_csv(&rec, &read_csv(&csv).unwrap());
        let last = rec.events.last().expect("events");
        assert_eq!((last.0.as_str(), last.2.as_str()), ("/events", "ERROR"));
        assert!(last.3.contains("run failed at t = 12.85") && last.3.contains("chattering"), "{last:?}");
        Completion::Completed
    }

    fn streams_over_grpc_to_a_server_on_loopback() -> Completion {
        let _serial = one_rerun_process_at_a_time();
        let dir = scratch("grpc");
        let received = dir.join("received.rrd");
        let server = Server::start(&received);
        let path = common::model_path("models/examples/bouncing_ball.toml");
        let csv = dir.join("ball.csv");
        let out = blocksim(&["run", s(&path), "--connect", &server.url(), "--csv", s(&csv), "--events"]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(!stderr(&out).contains("warning"), "{}", stderr(&out));
        server.stop();
        let rec = read_rrd(&received);
        assert_eq!(rec.blueprints, 1);
        assert_matches_csv(&rec, &read_csv(&csv).unwrap());
        assert_events_match(&rec, &printed_events(&stdout(&out)));
        Completion::Completed
    }

    fn a_viewer_lost_mid_run_costs_one_warning_and_no_data() -> Completion {
        let _serial = one_rerun_process_at_a_time();
        let dir = scratch("lost");
        let server = Server::start(&dir.join("received.rrd"));
        let url = server.url();
        let path = common::model_path("models/examples/oscillator.toml");
        let (rrd, csv) = (dir.join("osc.rrd"), dir.join("osc.csv"));
        let exe = env!("CARGO_BIN_EXE_blocksim");
        // 2 s of simulated time at 2x real time: about 1 s, and the viewer goes at 0.4 s.
        let run = Command::new(exe)
            .args(["run", s(&path), "--connect", &url, "--rrd", s(&rrd), "--csv", s(&csv), "--realtime", "2"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(400));
        drop(server); // killed: the viewer vanishes without a goodbye
        let out = run.wait_with_output().unwrap();
        let err = stderr(&out);
        assert!(out.status.success(), "{err}");
        let warnings: Vec<&str> = err.lines().filter(|l| l.contains("warning")).collect();
        assert_eq!(warnings.len(), 1, "{err}");
        assert!(warnings[0].contains(&format!("Rerun viewer at {url} stopped receiving data")), "{err}");
        assert!(warnings[0].contains("the run goes on without it"), "{err}");
        let table = read_csv(&csv).unwrap();
        assert_eq!(table.times.last(), Some(&2.0));
        rrd_verify(&rrd);
        assert_matches_csv(&read_rrd(&rrd), &table);
        Completion::Completed
    }

    fn an_unreachable_viewer_is_a_warning_and_the_run_goes_on() {
        let dir = scratch("unreachable");
        let path = common::model_path("models/examples/oscillator.toml");
        let csv = dir.join("osc.csv");
        let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
        let out = blocksim(&["run", s(&path), "--connect", &url, "--csv", s(&csv)]);
        let err = stderr(&out);
        assert!(out.status.success(), "{err}");
        let warnings: Vec<&str> = err.lines().filter(|l| l.contains("warning")).collect();
        assert_eq!(warnings.len(), 1, "{err}");
        assert!(warnings[0].contains("nothing answered there") && warnings[0].contains(&url), "{err}");
        assert_eq!(read_csv(&csv).unwrap().times.len(), 2001);
    }

    fn bad_rerun_arguments_are_usage_errors() {
        let path = common::model_path("models/examples/oscillator.toml");
        let out = blocksim(&["run", s(&path), "--connect", "http://127.0.0.1:9876", "--quiet"]);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("not a Rerun viewer address"), "{}", stderr(&out));
        let out = blocksim(&["run", s(&path), "--realtime", "0", "--quiet"]);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("positive factor"), "{}", stderr(&out));
        let out = blocksim(&["run", s(&path), "--rerun", "--connect", "--quiet"]);
        assert_eq!(out.status.code(), Some(2));
    }

    fn rerun_without_a_viewer_says_how_to_install_one_and_finishes() {
        // `--rerun` streams to a viewer already listening on the default port rather than
        // spawning one: beside a test whose server listens there, this run would stream
        // into that recording (seen in CI: 1015 rows where the other run wrote 303).
        let _serial = one_rerun_process_at_a_time();
        let dir = scratch("noviewer");
        let path = common::model_path("models/examples/bouncing_ball.toml");
        let csv = dir.join("ball.csv");
        let empty = dir.join("empty-path");
        std::fs::create_dir_all(&empty).unwrap();
        let out = blocksim_env(&["run", s(&path), "--rerun", "--csv", s(&csv)], &[("PATH", s(&empty))]);
        let err = stderr(&out);
        assert!(out.status.success(), "{err}");
        assert!(err.contains(&format!("pip install rerun-sdk=={RERUN_VERSION}")), "{err}");
        assert_eq!(read_csv(&csv).unwrap().times.last(), Some(&10.0));
    }

    /// `--rerun` starts the `rerun` on PATH and streams to it. The `rerun` here is a
    /// stand-in that runs the real one as a loopback server saving what it gets.
    fn rerun_spawns_the_viewer_on_path_and_streams_to_it() -> Completion {
        let _serial = one_rerun_process_at_a_time();
        if TcpStream::connect(("127.0.0.1", 9876)).is_ok() {
            assert!(!in_ci(), "port 9876 is taken in CI");
            return Completion::ignored_with("a viewer already listens on port 9876, where `--rerun` connects");
        }
        let dir = scratch("spawn");
        let bin = dir.join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        let real = rerun_exe().display().to_string();
        let (received, pidfile, argsfile) = (dir.join("received.rrd"), dir.join("pid"), dir.join("args"));
        let script = format!(
            "#!/bin/sh\nif [ \"$1\" = --version ]; then exec '{real}' --version; fi\necho \"$@\" > '{}'\necho $$ > '{}'\nexec '{real}' --bind 127.0.0.1 --save '{}' \"$@\" >/dev/null 2>&1\n",
            argsfile.display(),
            pidfile.display(),
            received.display()
        );
        let fake = bin.join("rerun");
        std::fs::write(&fake, script).unwrap();
        Command::new("chmod").arg("+x").arg(&fake).status().unwrap();
        let path_var = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
        let model = common::model_path("models/examples/bouncing_ball.toml");
        let csv = dir.join("ball.csv");
        let out = blocksim_env(
            &["run", s(&model), "--rerun", "--csv", s(&csv), "--stop-time", "3 s"],
            &[("PATH", &path_var)],
        );
        let pid = std::fs::read_to_string(&pidfile).unwrap_or_default().trim().to_string();
        wait_until_saved(&received);
        // SIGINT ends the server; it was seen (under load) to stay up, so SIGTERM
        // follows if it does not.
        let alive =
            || Command::new("kill").args(["-0", &pid]).stderr(Stdio::null()).status().is_ok_and(|s| s.success());
        let stopped_within = |signal: &str, limit: Duration| {
            let _ = Command::new("kill").args([signal, &pid]).status();
            let start = Instant::now();
            while alive() && start.elapsed() < limit {
                std::thread::sleep(Duration::from_millis(50));
            }
            !alive()
        };
        let stopped =
            stopped_within("-INT", Duration::from_secs(15)) || stopped_within("-TERM", Duration::from_secs(10));
        assert!(stopped, "the spawned server did not stop on SIGINT or SIGTERM");
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(!stderr(&out).contains("warning"), "{}", stderr(&out));
        assert!(std::fs::read_to_string(&argsfile).unwrap().contains("--port=9876"));
        assert_matches_csv(&read_rrd(&received), &read_csv(&csv).unwrap());
        Completion::Completed
    }

    /// The real viewer, headless on a software Vulkan driver, renders the recording with
    /// its blueprint; the screenshot must not be blank. `BLOCKSIM_UPDATE_SCREENSHOT=1`
    /// also writes it to docs/viewer_bouncing_ball.png for the README.
    fn the_viewer_renders_a_recording_headless() -> Completion {
        let _serial = one_rerun_process_at_a_time();
        let dir = scratch("screenshot");
        let model = grouped_ball(&dir);
        let (rrd, png) = (dir.join("ball.rrd"), dir.join("ball.png"));
        let out = blocksim(&["run", s(&model), "--rrd", s(&rrd), "--quiet"]);
        assert!(out.status.success(), "{}", stderr(&out));
        let runtime = dir.join("xdg");
        std::fs::create_dir_all(&runtime).unwrap();
        let port = free_port().to_string();
        let shot = Command::new(rerun_exe())
            .args(["--headless", "--bind", "127.0.0.1", "--port", &port, "--window-size", "1280x720"])
            .arg("--screenshot-to")
            .arg(&png)
            .arg(&rrd)
            .env("XDG_RUNTIME_DIR", &runtime)
            // Only errors: no notification toasts over the plots.
            .env("RUST_LOG", "error")
            .output()
            .expect("rerun --headless");
        assert!(
            shot.status.success() && png.exists(),
            "rerun --headless --screenshot-to failed (a Vulkan driver, e.g. Debian's mesa-vulkan-drivers, is needed):\n{}",
            stderr(&shot)
        );
        let check = Command::new("python3").args(["-c", PNG_CHECK]).arg(&png).output().expect("python3");
        assert!(check.status.success(), "{}{}", stdout(&check), stderr(&check));
        if std::env::var("BLOCKSIM_UPDATE_SCREENSHOT").is_ok_and(|v| v == "1") {
            std::fs::copy(&png, common::repo_root().join("docs/viewer_bouncing_ball.png")).unwrap();
        }
        Completion::Completed
    }

    /// Fails unless the image has real content: many colours, and a good share of pixels
    /// away from the background colour.
    const PNG_CHECK: &str = r#"
import sys
from PIL import Image
im = Image.open(sys.argv[1]).convert("RGB")
w, h = im.size
small = im.resize((w // 4, h // 4))
pixels = list(small.getdata())
counts = {}
for p in pixels:
    counts[p] = counts.get(p, 0) + 1
background = max(counts.values())
share = 1 - background / len(pixels)
print(f"{w}x{h}, {len(counts)} colours, {share:.1%} off the background")
assert w >= 640 and h >= 360, "too small"
assert len(counts) > 50, "too few colours: blank"
assert share > 0.05, "nearly all background: blank"
"#;
}
