//! `blocksim linearize`, `blocksim modes` and `blocksim controllability`: the command
//! line of blocksim-analysis (docs/analysis.md).

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;

use blocksim_analysis::{
    controllability, linearize, modes, observability, AnalysisError, LinearModel, LinearizeSpec, Mode, ModeKind, Rank,
    RankTest,
};
use blocksim_engine::{expr, Dim, Library, Override, Simulation};

use crate::{report, usage_error, write_stdout, EXIT_RUN_FAILED};

/// The model and the operating point `linearize` and `controllability` linearise at.
#[derive(clap::Args)]
pub struct OperatingPoint {
    model: std::path::PathBuf,
    /// Override a model parameter: NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<Override>,
    /// Time of the operating point ("1.5 s"): the model runs from its start to there.
    #[arg(long)]
    at: String,
    /// Inputs, comma-separated. An output (`engine_torque.out`) is perturbed for every
    /// block that reads it; an input port (`clutch.normal_force`) only as its block reads it.
    #[arg(long, value_delimiter = ',', value_name = "BLOCK.PORT,...")]
    inputs: Vec<String>,
    /// Outputs, comma-separated block outputs (`clutch.slip_speed`); for controllability,
    /// those whose observability is tested.
    #[arg(long, value_delimiter = ',', value_name = "BLOCK.PORT,...")]
    outputs: Vec<String>,
}

/// How `linearize` writes the matrices.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum MatrixFormat {
    /// One row per entry: matrix,row,row_unit,column,column_unit,value (matrix A, B, C,
    /// D; x0, dx0, u0, y0 for the operating point, without a column).
    Csv,
    /// An object with time_s, states, inputs, outputs (name, unit), A, B, C, D (rows),
    /// x0, dx0, u0, y0, engaged.
    Json,
}

/// A time argument ("1.5 s", "300 ms", a bare number in s), not negative.
fn time(text: &str) -> Result<f64, ExitCode> {
    let q = expr::eval_text(text, &|_| None).map_err(|e| usage_error(format!("--at {text}: {}", e.message), e.help))?;
    if !q.fits(Some(Dim::TIME)) || !q.value.is_finite() || q.value < 0.0 {
        return Err(usage_error(format!("--at {text}: expected a time such as \"1.5 s\""), None));
    }
    Ok(q.value)
}

fn load(model: &Path, set: &[Override], library: &Library) -> Result<Simulation, ExitCode> {
    let sim = Simulation::from_path(model, set, library).map_err(report)?;
    crate::print_warnings(sim.warnings());
    Ok(sim)
}

fn analysis_error(e: AnalysisError) -> ExitCode {
    match e {
        AnalysisError::UnknownSignal { message, help } => usage_error(message, help),
        AnalysisError::BadTime { .. } | AnalysisError::Argument(_) => usage_error(e.to_string(), None),
        _ => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_RUN_FAILED)
        }
    }
}

fn write_output(text: &str, output: Option<&Path>) -> ExitCode {
    match output {
        Some(path) => match crate::create_parent(path).and_then(|()| std::fs::write(path, text)) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => usage_error(format!("cannot write {}: {e}", path.display()), None),
        },
        None => {
            write_stdout(format_args!("{text}"));
            ExitCode::SUCCESS
        }
    }
}

/// A model run to its operating point and linearised there.
struct Linearized {
    simulation: Simulation,
    linear: LinearModel,
}

/// The model linearised at its operating point, or the exit code of the error already
/// reported.
fn linearized(point: &OperatingPoint, library: &Library) -> Result<Linearized, ExitCode> {
    let time_s = time(&point.at)?;
    let mut simulation = load(&point.model, &point.set, library)?;
    let spec = LinearizeSpec { time_s, inputs: point.inputs.clone(), outputs: point.outputs.clone() };
    let linear = linearize(&mut simulation, &spec).map_err(analysis_error)?;
    Ok(Linearized { simulation, linear })
}

/// `blocksim linearize`.
pub fn linearize_command(
    point: &OperatingPoint,
    format: MatrixFormat,
    output: Option<&Path>,
    library: &Library,
) -> ExitCode {
    let lin = match linearized(point, library) {
        Ok(l) => l.linear,
        Err(code) => return code,
    };
    let text = match format {
        MatrixFormat::Csv => matrices_csv(&lin),
        MatrixFormat::Json => matrices_json(&lin),
    };
    write_output(&text, output)
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The linear model as one CSV row per entry.
pub fn matrices_csv(lin: &LinearModel) -> String {
    let mut s = String::from("matrix,row,row_unit,column,column_unit,value\n");
    let states: Vec<(&str, &str)> = lin.states.iter().map(|x| (x.name.as_str(), x.unit.as_str())).collect();
    let inputs: Vec<(&str, &str)> = lin.inputs.iter().map(|x| (x.name.as_str(), x.unit.as_str())).collect();
    let outputs: Vec<(&str, &str)> = lin.outputs.iter().map(|x| (x.name.as_str(), x.unit.as_str())).collect();
    for (name, m, rows, cols) in [
        ("A", &lin.a, &states, &states),
        ("B", &lin.b, &states, &inputs),
        ("C", &lin.c, &outputs, &states),
        ("D", &lin.d, &outputs, &inputs),
    ] {
        for (i, r) in rows.iter().enumerate() {
            for (j, c) in cols.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "{name},{},{},{},{},{:e}",
                    csv_field(r.0),
                    csv_field(r.1),
                    csv_field(c.0),
                    csv_field(c.1),
                    m[(i, j)]
                );
            }
        }
    }
    for (name, values, rows) in
        [("x0", &lin.x0, &states), ("dx0", &lin.dx0, &states), ("u0", &lin.u0, &inputs), ("y0", &lin.y0, &outputs)]
    {
        for (v, r) in values.iter().zip(rows.iter()) {
            let _ = writeln!(s, "{name},{},{},,,{v:e}", csv_field(r.0), csv_field(r.1));
        }
    }
    s
}

/// The linear model as JSON.
pub fn matrices_json(lin: &LinearModel) -> String {
    use serde_json::{json, Value};
    let rows = |m: &blocksim_analysis::DMatrix<f64>| -> Value {
        Value::Array((0..m.nrows()).map(|i| json!((0..m.ncols()).map(|j| m[(i, j)]).collect::<Vec<_>>())).collect())
    };
    let v = json!({
        "time_s": lin.time_s,
        "states": lin.states.iter().map(|s| json!({"name": s.name, "unit": s.unit, "block": s.block, "description": s.description})).collect::<Vec<_>>(),
        "inputs": lin.inputs.iter().map(|s| json!({"name": s.name, "unit": s.unit})).collect::<Vec<_>>(),
        "outputs": lin.outputs.iter().map(|s| json!({"name": s.name, "unit": s.unit})).collect::<Vec<_>>(),
        "A": rows(&lin.a), "B": rows(&lin.b), "C": rows(&lin.c), "D": rows(&lin.d),
        "x0": lin.x0, "dx0": lin.dx0, "u0": lin.u0, "y0": lin.y0,
        "engaged": lin.engaged,
    });
    format!("{}\n", serde_json::to_string_pretty(&v).unwrap_or_default())
}

/// `--sweep NAME=a:b:n`: n values of parameter NAME from a to b (quantities with units).
struct Sweep {
    name: String,
    values: Vec<f64>,
}

fn parse_sweep(text: &str) -> Result<Sweep, ExitCode> {
    let bad = || usage_error(format!("--sweep {text}: expected NAME=FROM:TO:COUNT, e.g. k_tw=3000:9000:7"), None);
    let (name, range) = text.split_once('=').ok_or_else(bad)?;
    let parts: Vec<&str> = range.split(':').collect();
    let [from, to, count] = parts[..] else { return Err(bad()) };
    let value = |t: &str| expr::eval_text(t.trim(), &|_| None).ok().map(|q| q.value).filter(|v| v.is_finite());
    let (Some(a), Some(b)) = (value(from), value(to)) else { return Err(bad()) };
    let n: usize = count.trim().parse().map_err(|_| bad())?;
    if !(1..=1000).contains(&n) {
        return Err(usage_error(format!("--sweep {text}: COUNT is 1 to 1000"), None));
    }
    let values = (0..n).map(|k| if n == 1 { a } else { a + (b - a) * k as f64 / (n - 1) as f64 }).collect();
    Ok(Sweep { name: name.trim().to_string(), values })
}

/// `blocksim modes`.
pub fn modes_command(
    model: &Path,
    set: &[Override],
    at: &[String],
    sweep: Option<&str>,
    csv: Option<&Path>,
    svg: Option<&Path>,
    max_hz: Option<f64>,
    library: &Library,
) -> ExitCode {
    let mut times = Vec::new();
    for a in at {
        match time(a) {
            Ok(t) => times.push(t),
            Err(code) => return code,
        }
    }
    let sweep = match sweep.map(parse_sweep).transpose() {
        Ok(s) => s,
        Err(code) => return code,
    };
    let cases: Vec<Option<f64>> = match &sweep {
        Some(s) => s.values.iter().map(|&v| Some(v)).collect(),
        None => vec![None],
    };
    // (x, frequency, damping) of the oscillatory modes, for the plot.
    let mut points: Vec<(f64, f64, f64)> = Vec::new();
    let mut table =
        String::from("parameter,value,time_s,mode,kind,frequency_hz,damping_ratio,eigenvalue_re,eigenvalue_im,shape\n");
    for case in &cases {
        let mut overrides = set.to_vec();
        if let (Some(s), Some(v)) = (&sweep, case) {
            overrides.retain(|o| o.name != s.name);
            overrides.push(Override { name: s.name.clone(), value: format!("{v:e}") });
        }
        for &t in &times {
            let mut sim = match load(model, &overrides, library) {
                Ok(s) => s,
                Err(code) => return code,
            };
            let lin = match linearize(&mut sim, &LinearizeSpec::at(t)) {
                Ok(l) => l,
                Err(e) => return analysis_error(e),
            };
            let ms = match modes(&lin) {
                Ok(m) => m,
                Err(e) => return analysis_error(e),
            };
            let header = match (&sweep, case) {
                (Some(s), Some(v)) => format!("{} = {v}, t = {t} s", s.name),
                _ => format!("t = {t} s"),
            };
            print_modes(&header, &lin, &ms, max_hz);
            let x = case.unwrap_or(t);
            points.extend(
                ms.iter()
                    .filter(|m| m.kind == ModeKind::Oscillatory && max_hz.is_none_or(|f| m.frequency_hz <= f))
                    .map(|m| (x, m.frequency_hz, m.damping_ratio)),
            );
            for (k, m) in ms.iter().enumerate() {
                let text = |entries: &[blocksim_analysis::ShapeEntry]| {
                    let parts: Vec<String> =
                        entries.iter().map(|e| format!("{} {:.4}@{:.1}", e.shaft, e.amplitude, e.phase_deg)).collect();
                    csv_field(&parts.join("; "))
                };
                let _ = writeln!(
                    table,
                    "{},{},{t},{},{},{:e},{:e},{:e},{:e},{},{}",
                    sweep.as_ref().map_or("", |s| s.name.as_str()),
                    case.map(|v| format!("{v:e}")).unwrap_or_default(),
                    k + 1,
                    kind_name(m.kind),
                    m.frequency_hz,
                    m.damping_ratio,
                    m.eigenvalue.re,
                    m.eigenvalue.im,
                    text(&m.group_shape),
                    text(&m.shape)
                );
            }
        }
    }
    if let Some(path) = svg {
        let x_label = match &sweep {
            Some(s) => format!("{} (SI)", s.name),
            None => "time of the operating point (s)".to_string(),
        };
        let plot = campbell_svg(&points, &x_label, max_hz.unwrap_or(20.0));
        match crate::create_parent(path).and_then(|()| std::fs::write(path, plot)) {
            Ok(()) => outln!("plot written to {}", path.display()),
            Err(e) => return usage_error(format!("cannot write {}: {e}", path.display()), None),
        }
    }
    match csv {
        Some(path) => match crate::create_parent(path).and_then(|()| std::fs::write(path, table)) {
            Ok(()) => {
                outln!("modes written to {}", path.display());
                ExitCode::SUCCESS
            }
            Err(e) => usage_error(format!("cannot write {}: {e}", path.display()), None),
        },
        None => ExitCode::SUCCESS,
    }
}

fn kind_name(kind: ModeKind) -> &'static str {
    match kind {
        ModeKind::Oscillatory => "oscillatory",
        ModeKind::Aperiodic => "aperiodic",
        ModeKind::Zero => "zero",
    }
}

fn print_modes(header: &str, lin: &LinearModel, ms: &[Mode], max_hz: Option<f64>) {
    outln!(
        "{header}: {} independent states{}",
        lin.states.len(),
        if lin.engaged.is_empty() { String::new() } else { format!("; engaged: {}", lin.engaged.join(", ")) }
    );
    outln!(
        "  {:>3}  {:<11} {:>12} {:>9}  {:<28}  shape by shaft group (amplitude@phase deg), or the state",
        "#",
        "kind",
        "f_n (Hz)",
        "zeta",
        "eigenvalue (1/s)"
    );
    for (k, m) in ms.iter().enumerate() {
        if max_hz.is_some_and(|f| m.frequency_hz > f) {
            continue;
        }
        let lambda = if m.eigenvalue.im != 0.0 {
            format!("{:.4e} +- {:.4e}i", m.eigenvalue.re, m.eigenvalue.im)
        } else {
            format!("{:.4e}", m.eigenvalue.re)
        };
        let shape = if m.group_shape.is_empty() {
            format!("(no shaft) {}", m.dominant_state)
        } else {
            let groups: Vec<String> =
                m.group_shape.iter().map(|e| format!("{} {:.3}@{:.0}", e.shaft, e.amplitude, e.phase_deg)).collect();
            groups.join(", ")
        };
        outln!(
            "  {:>3}  {:<11} {:>12.4} {:>9.4}  {:<28}  {shape}",
            k + 1,
            kind_name(m.kind),
            m.frequency_hz,
            m.damping_ratio,
            lambda
        );
    }
}

/// `blocksim controllability`.
pub fn controllability_command(point: &OperatingPoint, rtol: f64, library: &Library) -> ExitCode {
    let (inputs, outputs) = (&point.inputs, &point.outputs);
    if inputs.is_empty() && outputs.is_empty() {
        return usage_error(
            "controllability needs --inputs (and observability --outputs)".into(),
            Some("e.g. --inputs clutch_torque.out,engine_torque.out".into()),
        );
    }
    let (sim, lin) = match linearized(point, library) {
        Ok(l) => (l.simulation, l.linear),
        Err(code) => return code,
    };
    let t = lin.time_s;
    outln!(
        "{} at t = {t} s: {} independent states [{}]{}",
        sim.model().name,
        lin.states.len(),
        lin.states.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
        if lin.engaged.is_empty() { String::new() } else { format!("; engaged: {}", lin.engaged.join(", ")) }
    );
    if !inputs.is_empty() {
        let all: Vec<usize> = (0..lin.inputs.len()).collect();
        match controllability(&lin, &all, rtol) {
            Ok(r) => print_rank(&r),
            Err(e) => return analysis_error(e),
        }
    }
    if !outputs.is_empty() {
        let all: Vec<usize> = (0..lin.outputs.len()).collect();
        match observability(&lin, &all, rtol) {
            Ok(r) => print_rank(&r),
            Err(e) => return analysis_error(e),
        }
    }
    ExitCode::SUCCESS
}

fn print_rank(r: &Rank) {
    let (what, from, directions) = match r.test {
        RankTest::Controllability => {
            ("controllable", "inputs", "uncontrollable combinations c'x (no input moves them from rest)")
        }
        RankTest::Observability => ("observable", "outputs", "unobservable directions x (the outputs do not see them)"),
    };
    outln!(
        "\n{}: rank {} of {} with {from} [{}]: {}",
        match r.test {
            RankTest::Controllability => "controllability",
            RankTest::Observability => "observability",
        },
        r.rank,
        r.n,
        r.signals.join(", "),
        if r.is_full() { what.to_string() } else { format!("not {what}") }
    );
    outln!(
        "  Krylov staircase, relative tolerance {:e}: smallest kept {:.3e}, largest dropped {:.3e}",
        r.rtol,
        r.kept.iter().copied().fold(f64::INFINITY, f64::min),
        r.largest_dropped
    );
    if !r.directions.is_empty() {
        outln!("  {directions}:");
        for d in &r.directions {
            let terms: Vec<String> =
                d.components.iter().map(|c| format!("{:+.6} {}", c.coefficient, c.state)).collect();
            outln!("    {}", terms.join(" "));
        }
    }
    outln!(
        "  PBH per mode, {}:",
        match r.test {
            RankTest::Controllability => "sigma_min([A - lambda I, B]) / |[A, B]|",
            RankTest::Observability => "sigma_min([A' - lambda I, C']) / |[A', C']|",
        }
    );
    for m in &r.modes {
        let flag = match (m.relative_sigma <= r.rtol, r.test) {
            (false, _) => "",
            (true, RankTest::Controllability) => "  <- not excited by the inputs",
            (true, RankTest::Observability) => "  <- not seen by the outputs",
        };
        outln!("    lambda = {:>11.4e} {:+.4e}i  {:.3e}{flag}", m.eigenvalue.re, m.eigenvalue.im, m.relative_sigma);
    }
}

/// An axis label: four significant digits, no trailing zeros.
fn tick(v: f64) -> String {
    let digits = if v == 0.0 { 0 } else { (3 - v.abs().log10().floor() as i32).max(0) as usize };
    let text = format!("{v:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// Natural frequency over the case (time or swept value) of every oscillatory mode up to
/// `max_hz`, as dots coloured by damping ratio, with the 2-10 Hz shuffle band of seed 002
/// shaded: a Campbell-style map, SVG written by hand.
fn campbell_svg(points: &[(f64, f64, f64)], x_label: &str, max_hz: f64) -> String {
    let (w, h, left, right, top, bottom) = (640.0, 400.0, 70.0, 20.0, 20.0, 50.0);
    let (x0, x1) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (x0, x1) = if x0.is_finite() && x1 > x0 { (x0, x1) } else { (x0.min(0.0) - 0.5, x0.max(0.0) + 0.5) };
    let pad = 0.05 * (x1 - x0);
    let (x0, x1) = (x0 - pad, x1 + pad);
    let sx = |x: f64| left + (x - x0) / (x1 - x0) * (w - left - right);
    let sy = |f: f64| h - bottom - f / max_hz * (h - top - bottom);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n"
    );
    let band_top = sy(10.0f64.min(max_hz));
    let band_bottom = sy(2.0f64.min(max_hz));
    let _ = writeln!(
        s,
        "<rect x=\"{left}\" y=\"{band_top:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#fde9c8\"/>\n\
         <text x=\"{:.1}\" y=\"{:.1}\" fill=\"#a06000\">shuffle range 2-10 Hz (seed 002)</text>",
        w - left - right,
        band_bottom - band_top,
        left + 6.0,
        band_top + 14.0
    );
    for k in 0..=5 {
        let f = max_hz * k as f64 / 5.0;
        let y = sy(f);
        let _ = writeln!(
            s,
            "<line x1=\"{left}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/>\n\
             <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            w - right,
            left - 6.0,
            y + 4.0,
            tick(f)
        );
    }
    for k in 0..=4 {
        let x = x0 + (x1 - x0) * k as f64 / 4.0;
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            sx(x),
            h - bottom + 16.0,
            tick(x)
        );
    }
    let _ = writeln!(
        s,
        "<line x1=\"{left}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"black\"/>\n\
         <line x1=\"{left}\" y1=\"{top}\" x2=\"{left}\" y2=\"{:.1}\" stroke=\"black\"/>\n\
         <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n\
         <text x=\"16\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {:.1})\">natural frequency (Hz)</text>",
        h - bottom,
        w - right,
        h - bottom,
        h - bottom,
        (left + w - right) / 2.0,
        h - 12.0,
        x_label.replace('&', "&amp;").replace('<', "&lt;"),
        (top + h - bottom) / 2.0,
        (top + h - bottom) / 2.0
    );
    for &(x, f, zeta) in points.iter().filter(|p| p.1 <= max_hz) {
        // Light damping dark red, heavy damping pale blue.
        let z = zeta.clamp(0.0, 1.0);
        let (r, g, b) = ((200.0 * (1.0 - z) + 80.0 * z) as u8, (30.0 + 130.0 * z) as u8, (30.0 + 200.0 * z) as u8);
        let _ = writeln!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"5\" fill=\"rgb({r},{g},{b})\"><title>{f:.3} Hz, zeta {zeta:.3}</title></circle>",
            sx(x),
            sy(f)
        );
    }
    s.push_str("</svg>\n");
    s
}
