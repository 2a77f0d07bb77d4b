//! The seed systems as shipped DCT models: models/dct_self_energizing.toml (seed 003:
//! self-energizing clutch actuators, Fig. 8 scenario, actuator energy with and without the
//! self-energizing feedback) and models/dct_hydraulic.toml (seed 002: VFS-valve-fed clutch
//! pistons, power-on upshift with torque and inertia phase).
//! `cargo test --test evals dct -- --nocapture` prints the figures.

use super::common::{model_path, run_model, Outcome};

fn run(relative: &str, sets: &[&str]) -> Outcome {
    let out = run_model(&model_path(relative), sets, None, &mut []).unwrap_or_else(|e| panic!("{}", e.render()));
    if let Err(e) = &out.result.outcome {
        panic!("{relative} {sets:?} failed: {e}");
    }
    out
}

/// Value of `signal` at the first sample at or after `t` (the output grid holds both
/// sides of every event; the first one is taken).
fn at(out: &Outcome, signal: &str, t: f64) -> f64 {
    let times = &out.memory.times;
    let k = times.iter().position(|&x| x >= t - 1e-12).unwrap_or(times.len() - 1);
    out.series(signal)[k]
}

/// Linear interpolation of `y` over `times` at `t` (first of duplicated event times).
fn interp(times: &[f64], y: &[f64], t: f64) -> f64 {
    let k = times.partition_point(|&x| x < t);
    if k == 0 {
        return y[0];
    }
    if k >= times.len() {
        return *y.last().unwrap();
    }
    let (t0, t1) = (times[k - 1], times[k]);
    if t1 <= t0 {
        return y[k];
    }
    y[k - 1] + (y[k] - y[k - 1]) * (t - t0) / (t1 - t0)
}

// ------------------------------------------------------------------ seed 003

const SE: &str = "models/dct_self_energizing.toml";
/// The self_energizing_actuator's default no-slip band (rad/s).
const SLIP_BAND: f64 = 1e-3;
const N_AE: f64 = 944.0;

/// Scenario windows of the model (its parameters t_launch, t_up, t_brake, t_down).
const PHASES: [(&str, f64, f64); 5] = [
    ("launch + 1st", 0.5, 5.0),
    ("upshift", 5.0, 6.0),
    ("2nd, 5 %", 6.0, 8.0),
    ("engine braking", 8.0, 10.0),
    ("downshift", 10.0, 12.0),
];

#[test]
fn self_energizing_dct_actuator_energy() {
    let se = run(SE, &[]);
    let ne = run(SE, &["energizing=0"]);
    println!("dct_self_energizing (seed 003, Fig. 8 / 9(c)): cumulative motor electrical energy, integral of u_m i_m");
    println!("  {:<16} {:>12} {:>12} {:>12} {:>12}", "phase", "act1 SE J", "act1 NE J", "act2 SE J", "act2 NE J");
    let mut table = Vec::new();
    for (name, t0, t1) in PHASES {
        let d = |o: &Outcome, s: &str| at(o, s, t1) - at(o, s, t0);
        let row = [d(&se, "energy1.out"), d(&ne, "energy1.out"), d(&se, "energy2.out"), d(&ne, "energy2.out")];
        println!("  {name:<16} {:>12.3} {:>12.3} {:>12.3} {:>12.3}", row[0], row[1], row[2], row[3]);
        table.push(row);
    }
    let last = |o: &Outcome, s: &str| *o.series(s).last().unwrap();
    let totals =
        [last(&se, "energy1.out"), last(&ne, "energy1.out"), last(&se, "energy2.out"), last(&ne, "energy2.out")];
    println!(
        "  {:<16} {:>12.3} {:>12.3} {:>12.3} {:>12.3}",
        "total 0-12 s", totals[0], totals[1], totals[2], totals[3]
    );

    // The seed's qualitative result, phase by phase (section IV-A):
    // launch: clutch 1 torque and actuation torque in the same direction -> SE less;
    assert!(table[0][0] < table[0][1], "actuator 1, launch: SE {} J !< NE {} J", table[0][0], table[0][1]);
    // upshift: clutch 2 engaged with positive torque -> SE less;
    assert!(table[1][2] < table[1][3], "actuator 2, upshift: SE {} J !< NE {} J", table[1][2], table[1][3]);
    // engine braking: negative torque through clutch 2, positive actuation -> SE more;
    assert!(table[3][2] > table[3][3], "actuator 2, engine braking: SE {} J !> NE {} J", table[3][2], table[3][3]);
    // power-off downshift: clutch 1 engaged against negative torque -> SE more.
    assert!(table[4][0] > table[4][1], "actuator 1, downshift: SE {} J !> NE {} J", table[4][0], table[4][1]);
    // Overall the self-energizing actuators use less (the positive torques dominate).
    assert!(totals[0] + totals[2] < totals[1] + totals[3]);

    // The same statement instant by instant: the power difference P_SE - P_NE integrated
    // where the clutch torque T_c and the actuation torque (motor torque, positive in the
    // engaging direction) share their direction, and where they are opposite.
    for i in [1, 2] {
        let ts = &se.memory.times;
        let (pse, tc, tm) = (
            se.series(&format!("power{i}.out")),
            se.series(&format!("clutch{i}.torque")),
            se.series(&format!("motor{i}.torque")),
        );
        let pne = ne.series(&format!("power{i}.out"));
        let (mut same, mut opposite) = (0.0, 0.0);
        for k in 1..ts.len() {
            let dt = ts[k] - ts[k - 1];
            if dt <= 0.0 {
                continue;
            }
            let tm_ = 0.5 * (ts[k] + ts[k - 1]);
            let d = 0.5 * (pse[k] + pse[k - 1]) - interp(&ne.memory.times, &pne, tm_);
            let s = 0.5 * (tc[k] + tc[k - 1]) * 0.5 * (tm[k] + tm[k - 1]);
            // Only where the clutch torque matters for the motor (|T_c| / N_ae above 1 mN*m).
            if (0.5 * (tc[k] + tc[k - 1])).abs() / N_AE < 1e-3 {
                continue;
            }
            if s > 0.0 {
                same += d * dt;
            } else {
                opposite += d * dt;
            }
        }
        println!(
            "  actuator {i}: E_SE - E_NE where T_c, T_a share direction {same:+.3} J, where opposite {opposite:+.3} J"
        );
        assert!(same < 0.0, "actuator {i}: self-energizing should save energy where the torques share direction");
        assert!(opposite > 0.0, "actuator {i}: self-energizing should cost energy where the torques are opposite");
    }
}

/// The actuator block computes its own clutch torque s mu R_c F_n from the sign of the
/// clutch's slip; the dry_clutch transmits n mu_k R F_n while slipping and the network's
/// constraint torque while locked. Report where they agree.
#[test]
fn self_energizing_dct_two_clutch_torques() {
    let out = run(SE, &[]);
    println!("dct_self_energizing: actuator clutch_torque (s mu R_c F_n) vs dry_clutch torque");
    for i in [1, 2] {
        let mode = out.series(&format!("clutch{i}.mode"));
        let tc = out.series(&format!("clutch{i}.torque"));
        let ta = out.series(&format!("actuator{i}.clutch_torque"));
        let slip = out.series(&format!("clutch{i}.slip_speed"));
        let (mut slip_err, mut slip_max, mut lock_err, mut lock_n, mut slip_n) = (0.0f64, 0.0f64, 0.0f64, 0, 0);
        let mut in_band = 0;
        for k in 0..tc.len() {
            // Within the actuator's no-slip band (slip_band, default 1e-3 rad/s: the last
            // microseconds before a lock-up, the first after a breakaway) its s is 0; the
            // left side of its located crossing of the band's edge may sit a hair outside it.
            if mode[k] == 1.0 && slip[k].abs() <= SLIP_BAND * (1.0 + 1e-6) {
                in_band += 1;
            } else if mode[k] == 1.0 {
                slip_err = slip_err.max((ta[k] - tc[k]).abs());
                slip_max = slip_max.max(tc[k].abs());
                slip_n += 1;
            } else if mode[k] == 2.0 {
                lock_err = lock_err.max((ta[k] - tc[k]).abs());
                lock_n += 1;
            }
        }
        println!(
            "  clutch {i}: slipping ({slip_n} samples, {in_band} more within the no-slip band) max |difference| {slip_err:.3e} \
             N*m (peak |T_c| {slip_max:.1} N*m); locked ({lock_n} samples) max |difference| {lock_err:.1} N*m"
        );
        // Those samples are event rows at the ends of slipping: a few per lock-up or breakaway.
        let clutch = format!("clutch{i}");
        let ends = out
            .result
            .events
            .iter()
            .filter(|e| e.block == clutch && (e.message.starts_with("locked") || e.message.starts_with("breakaway")))
            .count();
        assert!(
            in_band <= 4 * ends,
            "clutch {i}: {in_band} slipping samples within the no-slip band, {ends} lock-ups/breakaways"
        );
        assert!(slip_err <= 1e-9 * slip_max.max(1.0), "slipping: the two computations agree (eq. 8 = n mu_k R F_n)");
        assert!(lock_err > 10.0, "locked: the actuator block's torque is not the transmitted torque");
    }
}

/// The power-on upshift hands the torque over without tie-up: the off-going clutch 1 is
/// released to its slip point as the torque phase starts and never transmits negative
/// torque (which clutch 2 would then be driving back through the gearbox).
#[test]
fn self_energizing_dct_upshift_without_tie_up() {
    let out = run(SE, &[]);
    let ts = &out.memory.times;
    let (t1, t2) = (out.series("clutch1.torque"), out.series("clutch2.torque"));
    let torque_phase: Vec<usize> = (0..ts.len()).filter(|&k| ts[k] >= 5.0 && ts[k] <= 5.8).collect();
    let (k_min, min_t1) =
        torque_phase.iter().map(|&k| (k, t1[k])).fold((0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a });
    let opposed = torque_phase.iter().filter(|&&k| t1[k] < -0.1 && t2[k] > 0.1).count();
    println!(
        "dct_self_energizing upshift: clutch 1 torque min {min_t1:.3} N*m at {:.4} s; {opposed} samples with the clutches \
         opposed",
        ts[k_min]
    );
    assert!(min_t1 > -0.1, "clutch 1 driven backwards in the upshift: {min_t1} N*m at {} s", ts[k_min]);
    assert_eq!(opposed, 0, "clutch tie-up in the upshift");
}

// ------------------------------------------------------------------ seed 002

const HY: &str = "models/dct_hydraulic.toml";
const T_S: f64 = 0.5; // start of the torque phase (t_s)

#[test]
fn hydraulic_dct_power_on_upshift() {
    let out = run(HY, &[]);
    let t = &out.memory.times;
    let (m1, m2) = (out.series("clutch1.mode"), out.series("clutch2.mode"));
    let (s1, s2) = (out.series("clutch1.slip_speed"), out.series("clutch2.slip_speed"));
    let (tq1, tq2) = (out.series("clutch1.torque"), out.series("clutch2.torque"));
    let (c1, c2) = (out.series("clutch1.capacity"), out.series("clutch2.capacity"));
    let t_out = out.series("driveshaft.torque");
    let p1 = out.series("cl1/chamber.p");
    let p2 = out.series("cl2/chamber.p");

    // Oncoming clutch locks, and stays locked to the end.
    let k_lock = (0..t.len()).find(|&k| t[k] > T_S && m2[k] == 2.0).expect("clutch 2 locks");
    let t_lock = t[k_lock];
    assert!(m2[k_lock..].iter().all(|&m| m == 2.0), "clutch 2 stays locked");
    assert_eq!(*m1.last().unwrap(), 0.0, "clutch 1 open at the end");
    let k_open = (0..t.len()).find(|&k| t[k] > T_S && m1[k] == 0.0).expect("clutch 1 opens");

    // No tie-up: never both clutches slipping in opposite directions (each then transmits its
    // full capacity, against each other), and the off-going clutch, while locked, is not
    // driven backwards by more than a few N*m.
    let mut both_opposing = 0;
    let mut min_tq1_overlap = f64::INFINITY;
    let mut min_tq1_fill = f64::INFINITY;
    let mut max_overlap_ratio = 0.0f64;
    for k in 0..t.len() {
        if m1[k] == 1.0 && m2[k] == 1.0 && s1[k] * s2[k] < 0.0 {
            both_opposing += 1;
        }
        if m1[k] >= 1.0 && m2[k] >= 1.0 && t[k] < T_S {
            min_tq1_fill = min_tq1_fill.min(tq1[k]);
        }
        if m1[k] >= 1.0 && m2[k] >= 1.0 && t[k] >= T_S {
            min_tq1_overlap = min_tq1_overlap.min(tq1[k]);
            if m1[k] == 1.0 && m2[k] == 1.0 && c1[k] > 0.0 && c2[k] > 0.0 {
                max_overlap_ratio = max_overlap_ratio.max((tq1[k] / c1[k]).min(tq2[k] / c2[k]));
            }
        }
    }

    // Output torque hole: the driveshaft torque just before the shift (mean over 0.1 s)
    // against its minimum from the torque phase to lock-up.
    let window = |a: f64, b: f64| (0..t.len()).filter(move |&k| t[k] >= a && t[k] <= b);
    let before: Vec<f64> = window(T_S - 0.1, T_S).map(|k| t_out[k]).collect();
    let before = before.iter().sum::<f64>() / before.len() as f64;
    let (k_min, min_during) =
        window(T_S, t_lock).map(|k| (k, t_out[k])).fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    let after: Vec<f64> = window(t_lock + 0.15, t[t.len() - 1]).map(|k| t_out[k]).collect();
    let after = after.iter().sum::<f64>() / after.len() as f64;

    // Prefill: clutch 2 mode changes before the torque phase.
    let m2_changes_prefill = (1..t.len()).filter(|&k| t[k] < T_S && m2[k] != m2[k - 1]).count();
    // Start-up: largest deviation from the t = 0 values before the first command change.
    let x1 = out.series("cl1/valve/spool.x");
    let x2 = out.series("cl2/valve/spool.x");
    let quiet: Vec<usize> = (0..t.len()).filter(|&k| t[k] < T_S - 0.3).collect();
    let drift = |y: &[f64]| quiet.iter().map(|&k| (y[k] - y[0]).abs()).fold(0.0, f64::max);
    let start_drift = [drift(&p1), drift(&p2), drift(&x1), drift(&x2)];
    let start_modes_hold = quiet.iter().all(|&k| m1[k] == 2.0 && m2[k] == 0.0);

    println!("dct_hydraulic (seed 002): power-on upshift 1 -> 2");
    println!(
        "  start-up (0 .. {:.1} s): clutch 1 at {:.4} bar, drift {:.1} Pa; clutch 2 at {:.4} bar, drift {:.1} Pa; spool drift {:.2e} / {:.2e} m",
        T_S - 0.3,
        p1[0] / 1e5,
        start_drift[0],
        p2[0] / 1e5,
        start_drift[1],
        start_drift[2],
        start_drift[3]
    );
    println!("  prefill: clutch 2 mode changes {m2_changes_prefill}");
    println!("  torque phase from {T_S} s; clutch 1 open at {:.4} s; clutch 2 locked at {t_lock:.4} s (inertia phase {:.3} s)", t[k_open], t_lock - t[k_open]);
    println!(
        "  clutch pressures before the shift: clutch 1 {:.3} bar, at the end clutch 2 {:.3} bar (absolute)",
        at(&out, "cl1/chamber.p", T_S - 0.01) / 1e5,
        p2.last().unwrap() / 1e5
    );
    println!(
        "  clutch 2 pressure peak in the prefill {:.2} bar (absolute), clutch 1 pressure at the end {:.3} bar",
        window(0.0, T_S).map(|k| p2[k]).fold(0.0, f64::max) / 1e5,
        p1.last().unwrap() / 1e5
    );
    println!("  tie-up: samples with both slipping in opposite directions {both_opposing}; min clutch 1 torque while both engaged: torque phase {min_tq1_overlap:.2} N*m, prefill (clutch 2 piston impact on the pack) {min_tq1_fill:.2} N*m; max over both slipping of min(T/capacity) {max_overlap_ratio:.3}");
    println!("  output (driveshaft) torque: before {before:.1} N*m, minimum in the shift {min_during:.1} N*m at {:.4} s ({:.1} % of before), after lock-up {after:.1} N*m", t[k_min], 100.0 * min_during / before);
    println!("  (the ratio step i_2 / i_1 = {:.3} is the torque hole of an ideal torque phase)", 2.1 / 3.6);
    assert_eq!(both_opposing, 0, "clutch tie-up");
    assert!(min_tq1_overlap > -5.0, "off-going clutch driven backwards in the torque phase: {min_tq1_overlap} N*m");
    // The prefill lands clutch 2's piston softly: clutch 1 is not driven backwards by the
    // fill-end pressure spike, and clutch 2 closes onto the pack without chattering (a touch
    // and at most one lift-off and second touch: 3 mode changes).
    assert!(min_tq1_fill > -5.0, "off-going clutch driven backwards in the prefill: {min_tq1_fill} N*m");
    assert!(m2_changes_prefill <= 3, "clutch 2 chatters in the prefill: {m2_changes_prefill} mode changes");
    // Start-up in steady state: until the first command change (t_s - 300 ms) the clutch
    // pressures and valve spools stay where they start, clutch 1 locked, clutch 2 open, and
    // clutch 1 starts at its command (the valve's steady-state bound, tests/evals/hydraulics.rs).
    assert!(
        start_drift[0] < 100.0 && start_drift[1] < 100.0,
        "clutch pressures drift at the start: {start_drift:?} Pa"
    );
    // 0.1 um: a quarter of a percent of the 40 um port window (the lapped clutch 2 valve's
    // derived rest position is an approximation within about 10 nm).
    assert!(start_drift[2] < 1e-7 && start_drift[3] < 1e-7, "valve spools move at the start: {start_drift:?} m");
    assert!(start_modes_hold, "clutch modes change before the prefill");
    assert!((p1[0] - 10e5).abs() < 0.034e5, "clutch 1 starts at its 9 bar command: {} bar", p1[0] / 1e5);
    assert!(min_during < before && min_during > 0.3 * before, "a torque hole, not a reversal");
    assert!(t_lock < 1.2);
}
