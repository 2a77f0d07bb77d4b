//! `from_file`: signals interpolated from a CSV table read when the model is built.

use std::cell::Cell;
use std::path::Path;

use blocksim_engine::error::nearest;
use blocksim_engine::ports::PortDecl;
use blocksim_engine::units::parse_unit;
use blocksim_engine::{
    Block, BlockSpec, BlockType, BuildCtx, Ctx, Dim, EventCtx, ModelError, ModelErrorKind, ParamKind, ParamSpec, Port,
    Ports,
};

pub const SPEC: BlockSpec = BlockSpec {
    type_name: "from_file",
    category: "sources",
    summary: "Signals from a CSV table (time column plus data columns)",
    description: "Reads a CSV file once, when the model is built: lines starting with '#' are \
        comments, the first other line is the header (column names), every following line is one \
        row of numbers. Values are converted to SI with the units given in `units` (e.g. mph -> \
        m/s). Time must be strictly increasing; at least one row.\n\
        interpolation = \"linear\": y(t) = v_i + (v_{i+1} - v_i) (t - t_i)/(t_{i+1} - t_i) on \
        t_i <= t <= t_{i+1}. For tables of at most 10000 rows every breakpoint t_i is a time \
        event, so a variable-step solver never steps across a kink; larger tables have no events \
        (the solver's error control handles the kinks).\n\
        interpolation = \"previous\": y(t) = v_i for t_i <= t < t_{i+1} (zero-order hold). Mode: \
        the row in effect; every breakpoint is a time event (whatever the table size) at which \
        the row advances, so each jump is exact and recorded on both sides.\n\
        Outside [t_first, t_last]: extrapolation = \"clamp\" holds the first/last row; \"linear\" \
        (linear interpolation only) extends the first/last segment. Evaluation allocates \
        nothing: linear does one binary search over the time column per call, previous reads its row.",
    params: &[
        ParamSpec::required("file", ParamKind::Text { choices: &[] }, "CSV file, relative to the model file"),
        ParamSpec::optional(
            "time_column",
            ParamKind::Text { choices: &[] },
            "",
            "name of the time column; \"\" (the default) means the first column",
        ),
        ParamSpec::optional(
            "columns",
            ParamKind::Names,
            "[]",
            "column names to output, e.g. [\"speed_mph\"]; [] (the default) means every column except time",
        ),
        ParamSpec::optional(
            "units",
            ParamKind::Map(&ParamKind::Text { choices: &[] }),
            "{}",
            "unit of each column named, e.g. { time_s = \"s\", speed_mph = \"mph\" }; columns not listed are SI numbers without a unit (write \"1\" for a pure number)",
        ),
        ParamSpec::optional(
            "interpolation",
            ParamKind::Text { choices: &["linear", "previous"] },
            "linear",
            "\"linear\" between rows, or \"previous\" (hold the last row, jumps at breakpoints)",
        ),
        ParamSpec::optional(
            "extrapolation",
            ParamKind::Text { choices: &["clamp", "linear"] },
            "clamp",
            "outside the table: \"clamp\" (hold the end values) or \"linear\" (extend the end segments)",
        ),
    ],
    outputs: &[PortDecl::output("<column name>", "one output per selected column, named after it (SI; its unit the one `units` gives it)")],
    ..BlockSpec::EMPTY
};

pub const TYPE: BlockType = BlockType { spec: &SPEC, build };

/// Largest table for which linear interpolation schedules a time event at each breakpoint.
const MAX_EVENT_ROWS: usize = 10_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Interpolation {
    Linear,
    Previous,
}

#[derive(Clone)]
struct FromFile {
    names: Vec<String>,
    dims: Vec<Option<Dim>>,
    /// Breakpoints (s), strictly increasing.
    times: Vec<f64>,
    /// Row-major: values[row * names.len() + column], SI.
    values: Vec<f64>,
    interpolation: Interpolation,
    extrapolate_linear: bool,
    breakpoint_events: bool,
    /// Mode for `previous`: the row in effect (0 before the first breakpoint).
    row: usize,
    /// The last [`FromFile::passed`]: the next time is most often in the same interval.
    last_passed: Cell<usize>,
}

/// A column to read: its index in the file, its name and its unit.
struct Column {
    index: usize,
    name: String,
    scale: f64,
    dim: Option<Dim>,
}

fn build(ctx: &BuildCtx) -> Result<Box<dyn Block>, ModelError> {
    let path = ctx.path("file")?;
    let data_error = |message: String| {
        ctx.error_at(ModelErrorKind::DataFile, ctx.span_of("file"), message)
            .with_label(format!("in block `{}`", ctx.block_name))
    };
    let bytes =
        std::fs::read(&path).map_err(|e| data_error(format!("cannot read data file {}: {e}", path.display())))?;
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| data_error(format!("{}: {e}", path.display())))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.iter().all(String::is_empty) {
        return Err(data_error(format!("{}: no header line (column names) found", path.display())));
    }
    if let Some(k) = header.iter().position(String::is_empty) {
        return Err(data_error(format!("{}: column {} of the header has no name", path.display(), k + 1)));
    }
    for (k, name) in header.iter().enumerate() {
        if header[..k].contains(name) {
            return Err(data_error(format!("{}: column name `{name}` appears twice in the header", path.display())));
        }
    }

    let unknown_column = |span, what: &str, name: &str| {
        ctx.error_at(ModelErrorKind::DataFile, span, format!("{what} `{name}` is not a column of {}", path.display()))
            .with_label(format!("in block `{}`", ctx.block_name))
            .with_help(match nearest(name, header.iter().map(String::as_str)) {
                Some(n) => format!("did you mean `{n}`?"),
                None => format!("the columns are: {}", header.join(", ")),
            })
    };
    let find = |name: &str| header.iter().position(|h| h == name);

    let time_name = ctx.text("time_column")?;
    let time_index = if time_name.is_empty() {
        0
    } else {
        find(time_name).ok_or_else(|| unknown_column(ctx.span_of("time_column"), "time column", time_name))?
    };

    // The engine has checked the names are distinct; whether they are columns only the
    // file can say.
    let mut output_indices = ctx
        .names("columns")?
        .iter()
        .map(|name| find(&name.value).ok_or_else(|| unknown_column(name.span, "column", &name.value)))
        .collect::<Result<Vec<_>, _>>()?;
    if output_indices.is_empty() {
        output_indices = (0..header.len()).filter(|&k| k != time_index).collect();
    }
    if output_indices.is_empty() {
        return Err(data_error(format!("{} has only a time column: nothing to output", path.display())));
    }

    let mut scales = vec![(1.0, None); header.len()];
    for unit in ctx.entries("units")? {
        let index = find(unit.name).ok_or_else(|| unknown_column(unit.name_span, "unit given for", unit.name))?;
        let (scale, dim) = parse_unit(unit.text()?).map_err(|e| {
            ctx.error_at(e.kind, unit.span.inside_string(e.offset, e.len), e.message.clone()).with_help_opt(e.help)
        })?;
        scales[index] = (scale, Some(dim));
    }
    if let (_, Some(dim)) = scales[time_index] {
        if dim != Dim::TIME {
            return Err(
                ctx.error("units", format!("the time column `{}` needs a unit of time, not {dim}", header[time_index]))
            );
        }
    }

    let column =
        |index: usize| Column { index, name: header[index].clone(), scale: scales[index].0, dim: scales[index].1 };
    let time = column(time_index);
    let columns: Vec<Column> = output_indices.into_iter().map(column).collect();
    let (times, values) = read_rows(&mut reader, &path, &time, &columns).map_err(data_error)?;

    let interpolation = match ctx.text("interpolation")? {
        "previous" => Interpolation::Previous,
        _ => Interpolation::Linear,
    };
    let extrapolate_linear = ctx.text("extrapolation")? == "linear";
    if extrapolate_linear && interpolation == Interpolation::Previous {
        return Err(ctx
            .error("extrapolation", "linear extrapolation needs linear interpolation")
            .with_help("use extrapolation = \"clamp\" with interpolation = \"previous\""));
    }
    let breakpoint_events = interpolation == Interpolation::Previous || times.len() <= MAX_EVENT_ROWS;
    Ok(Box::new(FromFile {
        names: columns.iter().map(|c| c.name.clone()).collect(),
        dims: columns.iter().map(|c| c.dim).collect(),
        times,
        values,
        interpolation,
        extrapolate_linear,
        breakpoint_events,
        row: 0,
        last_passed: Cell::new(0),
    }))
}

/// Read the data rows: the time column and the output columns, in SI. Errors name the file,
/// line and column.
fn read_rows<R: std::io::Read>(
    reader: &mut csv::Reader<R>,
    path: &Path,
    time: &Column,
    columns: &[Column],
) -> Result<(Vec<f64>, Vec<f64>), String> {
    let mut times = Vec::new();
    let mut values = Vec::new();
    let mut previous: Option<(f64, u64)> = None;
    let mut record = csv::StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(format!("{}: {e}", path.display())),
        }
        let line = record.position().map_or(0, |p| p.line());
        let cell = |c: &Column| -> Result<f64, String> {
            let text = record.get(c.index).unwrap_or("");
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v * c.scale),
                _ => Err(format!(
                    "{}:{line}: column `{}` (column {}): \"{text}\" is not a finite number",
                    path.display(),
                    c.name,
                    c.index + 1
                )),
            }
        };
        let t = cell(time)?;
        if let Some((t_prev, line_prev)) = previous {
            if t <= t_prev {
                return Err(format!(
                    "{}:{line}: time {t} s is not after {t_prev} s on line {line_prev}: the time column `{}` must increase strictly",
                    path.display(),
                    time.name
                ));
            }
        }
        previous = Some((t, line));
        times.push(t);
        for c in columns {
            values.push(cell(c)?);
        }
    }
    if times.is_empty() {
        return Err(format!("{}: no data rows after the header", path.display()));
    }
    Ok((times, values))
}

impl FromFile {
    fn row(&self, i: usize) -> &[f64] {
        let m = self.names.len();
        &self.values[i * m..(i + 1) * m]
    }

    /// Number of breakpoints at or before `t`.
    /// The number of breakpoints at or before `t`.
    fn passed(&self, t: f64) -> usize {
        let (times, hint) = (&self.times, self.last_passed.get());
        let holds = (hint == 0 || times[hint - 1] <= t) && times.get(hint).is_none_or(|&next| next > t);
        if holds {
            return hint;
        }
        let passed = times.partition_point(|&ti| ti <= t);
        self.last_passed.set(passed);
        passed
    }
}

impl Block for FromFile {
    fn ports(&self, spec: &BlockSpec) -> Ports {
        let column = &spec.outputs[0];
        let outputs =
            self.names.iter().zip(&self.dims).map(|(n, d)| Port::like(column, n.clone()).with_dim(*d)).collect();
        Ports { inputs: vec![], outputs }
    }

    fn outputs(&self, ctx: &Ctx, y: &mut [f64]) {
        let n = self.times.len();
        if self.interpolation == Interpolation::Previous {
            y.copy_from_slice(self.row(self.row));
            return;
        }
        let j = self.passed(ctx.t);
        let clamped = if j == 0 {
            Some(0)
        } else if j == n {
            Some(n - 1)
        } else {
            None
        };
        match clamped {
            Some(i) if n == 1 || !self.extrapolate_linear => y.copy_from_slice(self.row(i)),
            _ => {
                let i = j.clamp(1, n - 1) - 1;
                let w = (ctx.t - self.times[i]) / (self.times[i + 1] - self.times[i]);
                for ((yk, a), b) in y.iter_mut().zip(self.row(i)).zip(self.row(i + 1)) {
                    *yk = a + (b - a) * w;
                }
            }
        }
    }

    fn has_modes(&self) -> bool {
        self.interpolation == Interpolation::Previous
    }

    fn on_event(&mut self, ev: &mut EventCtx) {
        if self.interpolation != Interpolation::Previous {
            return;
        }
        let row = self.passed(ev.t).saturating_sub(1);
        if row != self.row {
            self.row = row;
            ev.changed(format!("table row {} (t = {} s)", row + 1, self.times[row]));
        }
    }

    fn next_time_event(&self, t: f64) -> Option<f64> {
        if !self.breakpoint_events {
            return None;
        }
        self.times.get(self.passed(t)).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blocksim_engine::library::{build_block, build_block_in};
    use blocksim_engine::{EventCause, Scope};
    use std::path::PathBuf;

    /// The repository's copy of the EPA US06 schedule (models/data/).
    const US06: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/data/us06.csv");
    const MPH: f64 = 0.447_04;

    /// The remembered interval gives what a search of the breakpoints gives, whichever
    /// way and however far the time moves (breakpoints exactly, beyond both ends, NaN).
    #[test]
    fn the_remembered_interval_gives_what_a_search_gives() {
        let times = vec![0.0, 1.0, 2.5, 4.0, 4.5];
        let block = FromFile {
            names: vec!["v".into()],
            dims: vec![None],
            values: vec![0.0; times.len()],
            times: times.clone(),
            interpolation: Interpolation::Linear,
            extrapolate_linear: false,
            breakpoint_events: false,
            row: 0,
            last_passed: Cell::new(0),
        };
        let sweep = (0..120).map(|k| -0.5 + 0.05 * k as f64);
        let jumps = [-1.0, 0.0, 0.5, 1.0, 3.0, 2.5, 0.2, 4.5, 9.0, f64::NAN, 4.0, f64::NEG_INFINITY, f64::INFINITY];
        let near = [1.0 - 1e-16, 2.5 - 4e-16, 2.5, 4.5, 4.5 - 1e-15, 0.0, -0.0, -1e-300];
        for t in sweep.clone().chain(sweep.rev()).chain(jumps).chain(near) {
            assert_eq!(block.passed(t), times.partition_point(|&ti| ti <= t), "t = {t}");
        }
    }

    fn built(body: &str) -> Box<dyn Block> {
        build_block(&TYPE, body).unwrap_or_else(|e| panic!("{e}"))
    }

    fn failed(body: &str) -> ModelError {
        match build_block(&TYPE, body) {
            Ok(_) => panic!("built from_file with {body}"),
            Err(e) => e,
        }
    }

    /// A CSV file in the temp directory, unique per test and process.
    fn temp_csv(name: &str, text: &str) -> PathBuf {
        let path = std::env::temp_dir().join(format!("blocksim_from_file_{}_{name}.csv", std::process::id()));
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
        path
    }

    fn body(path: &Path, rest: &str) -> String {
        format!("file = \"{}\"\n{rest}", path.display())
    }

    fn out(b: &dyn Block, t: f64) -> Vec<f64> {
        let mut y = vec![f64::NAN; b.ports(&SPEC).outputs.len()];
        b.outputs(&Ctx { t, x: &[], u: &[] }, &mut y);
        y
    }

    fn event(b: &mut dyn Block, t: f64, cause: EventCause) -> bool {
        let mut msgs = Vec::new();
        let mut x = [];
        let mut ev = EventCtx::new(t, cause, &mut x, &[], &mut msgs);
        b.on_event(&mut ev);
        ev.has_changed()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn reads_us06_in_si() {
        let b = built(&format!("file = \"{US06}\"\nunits = {{ time_s = \"s\", speed_mph = \"mph\" }}"));
        let ports = b.ports(&SPEC);
        assert_eq!(ports.outputs.len(), 1);
        assert_eq!(ports.outputs[0].name, "speed_mph");
        assert_eq!(ports.outputs[0].dim, Some(Dim::SPEED));
        // Rows at 1 s and 2 s are both 0 mph; 6 s -> 0.2, 7 s -> 0.7; 10 s -> 6, 11 s -> 13.9.
        assert_eq!(out(b.as_ref(), 1.5)[0], 0.0);
        assert!(close(out(b.as_ref(), 6.5)[0], 0.45 * MPH));
        assert!(close(out(b.as_ref(), 10.25)[0], (6.0 + 0.25 * 7.9) * MPH));
        assert!(close(out(b.as_ref(), 12.0)[0], 20.5 * MPH));
        assert_eq!(out(b.as_ref(), 1e4)[0], 0.0, "clamped to the last row");
        // 601 rows, 1 Hz from 0 to 600 s: one breakpoint event per row.
        let mut t = -1.0;
        let mut events = 0;
        while let Some(te) = b.next_time_event(t) {
            assert!(te > t);
            assert_eq!(te, (events as f64).round());
            t = te;
            events += 1;
        }
        assert_eq!(events, 601);
        assert_eq!(t, 600.0);
    }

    #[test]
    fn us06_relative_to_model_dir_and_previous() {
        let dir = Path::new(US06).parent().unwrap_or(Path::new("/"));
        let b = build_block_in(
            &TYPE,
            "file = \"us06.csv\"\ncolumns = [\"speed_mph\"]\ninterpolation = \"previous\"",
            &Scope::new(),
            dir,
        );
        let mut b = b.unwrap_or_else(|e| panic!("{e}"));
        assert!(b.has_modes());
        assert!(!event(b.as_mut(), 0.0, EventCause::ModeCheck));
        assert!(event(b.as_mut(), 10.0, EventCause::TimeEvent));
        assert_eq!(out(b.as_ref(), 10.5)[0], 6.0, "no unit given: raw numbers");
        assert_eq!(out(b.as_ref(), 11.0)[0], 6.0, "held until the event at 11 s");
        assert_eq!(b.next_time_event(10.0), Some(11.0));
        assert!(event(b.as_mut(), 11.0, EventCause::TimeEvent));
        assert_eq!(out(b.as_ref(), 11.0)[0], 13.9);
    }

    #[test]
    fn linear_and_clamp_on_a_small_table() {
        let path = temp_csv("linear", "t,a,b\n0,0,10\n1,2,10\n3,0,4\n");
        let b = built(&body(&path, ""));
        let names: Vec<_> = b.ports(&SPEC).outputs.into_iter().map(|p| p.name).collect();
        assert_eq!(names, ["a", "b"]);
        assert!(!b.has_modes());
        assert_eq!(out(b.as_ref(), 0.5), [1.0, 10.0]);
        assert_eq!(out(b.as_ref(), 2.0), [1.0, 7.0]);
        assert_eq!(out(b.as_ref(), 3.0), [0.0, 4.0]);
        assert_eq!(out(b.as_ref(), -1.0), [0.0, 10.0]);
        assert_eq!(out(b.as_ref(), 5.0), [0.0, 4.0]);
        assert_eq!(b.next_time_event(0.0), Some(1.0));
        assert_eq!(b.next_time_event(3.0), None);
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn linear_extrapolation_and_selected_columns() {
        let path = temp_csv("extrap", "# comment\nx,time,y\n1,0,5\n3,2,5\n# inner comment\n7,4,5\n");
        let b = built(&body(&path, "time_column = \"time\"\ncolumns = [\"x\"]\nextrapolation = \"linear\""));
        assert_eq!(b.ports(&SPEC).outputs.len(), 1);
        assert_eq!(out(b.as_ref(), -2.0), [-1.0]);
        assert_eq!(out(b.as_ref(), 3.0), [5.0]);
        assert_eq!(out(b.as_ref(), 6.0), [11.0]);
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn single_row_is_constant() {
        let path = temp_csv("single", "t,v\n2,7.5\n");
        let b = built(&body(&path, "extrapolation = \"linear\""));
        assert_eq!(out(b.as_ref(), 0.0), [7.5]);
        assert_eq!(out(b.as_ref(), 9.0), [7.5]);
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn unreadable_file() {
        let err = failed("file = \"/nonexistent/blocksim/none.csv\"");
        assert_eq!(err.kind, ModelErrorKind::DataFile);
        assert!(err.message.contains("/nonexistent/blocksim/none.csv"), "{}", err.message);
        assert!(err.message.contains("No such file"), "{}", err.message);
    }

    #[test]
    fn missing_column_suggests_nearest() {
        let err = failed(&format!("file = \"{US06}\"\ncolumns = [\"speed_mhp\"]"));
        assert_eq!(err.kind, ModelErrorKind::DataFile);
        assert!(err.message.contains("speed_mhp"), "{}", err.message);
        assert_eq!(err.help.as_deref(), Some("did you mean `speed_mph`?"));
        let err = failed(&format!("file = \"{US06}\"\ntime_column = \"time\""));
        assert_eq!(err.help.as_deref(), Some("did you mean `time_s`?"));
        let err = failed(&format!("file = \"{US06}\"\nunits = {{ sped_mph = \"mph\" }}"));
        assert_eq!(err.help.as_deref(), Some("did you mean `speed_mph`?"));
    }

    #[test]
    fn non_numeric_cell_names_file_line_and_column() {
        let path = temp_csv("nonnumeric", "# header next\nt,v\n0,1\n1,abc\n");
        let err = failed(&body(&path, ""));
        assert_eq!(err.kind, ModelErrorKind::DataFile);
        let name = path.display().to_string();
        assert!(err.message.contains(&format!("{name}:4:")), "{}", err.message);
        assert!(err.message.contains("`v`") && err.message.contains("abc"), "{}", err.message);
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn time_must_increase() {
        let path = temp_csv("nonincreasing", "t,v\n0,1\n1,2\n1,3\n");
        let err = failed(&body(&path, ""));
        assert_eq!(err.kind, ModelErrorKind::DataFile);
        assert!(err.message.contains("increase"), "{}", err.message);
        assert!(err.message.contains(":4:"), "{}", err.message);
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn needs_rows_and_a_header() {
        let path = temp_csv("norows", "# only a header\nt,v\n");
        let err = failed(&body(&path, ""));
        assert_eq!(err.kind, ModelErrorKind::DataFile);
        assert!(err.message.contains("no data rows"), "{}", err.message);
        let path2 = temp_csv("empty", "# nothing\n");
        let err = failed(&body(&path2, ""));
        assert!(err.message.contains("no header"), "{}", err.message);
        let path3 = temp_csv("onlytime", "t\n0\n1\n");
        let err = failed(&body(&path3, ""));
        assert!(err.message.contains("nothing to output"), "{}", err.message);
        for p in [path, path2, path3] {
            let _ = std::fs::remove_file(p);
        }
    }

    #[test]
    fn ragged_row_is_an_error() {
        let path = temp_csv("ragged", "t,v\n0,1\n1\n");
        let err = failed(&body(&path, ""));
        assert_eq!(err.kind, ModelErrorKind::DataFile);
        assert!(err.message.contains(&path.display().to_string()), "{}", err.message);
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn bad_units_and_options() {
        let err = failed(&format!("file = \"{US06}\"\nunits = {{ time_s = \"mph\" }}"));
        assert!(err.message.contains("time"), "{}", err.message);
        let err = failed(&format!("file = \"{US06}\"\nunits = {{ speed_mph = \"furlongs\" }}"));
        assert_eq!(err.kind, ModelErrorKind::BadUnit);
        let err = failed(&format!("file = \"{US06}\"\nunits = {{ speed_mph = 3 }}"));
        assert_eq!(err.kind, ModelErrorKind::BadValue);
        assert_eq!(
            err.to_string(),
            "<test>:2:23: parameter `units.speed_mph` of block `test` must be a string, not an integer"
        );
        // One name is a list of one.
        let b = built(&format!("file = \"{US06}\"\ncolumns = \"speed_mph\""));
        assert_eq!(b.ports(&SPEC).outputs, vec![Port::output("speed_mph")]);
        let err = failed(&format!("file = \"{US06}\"\ncolumns = 3"));
        assert_eq!(
            err.to_string(),
            "<test>:2:11: parameter `columns` of block `test` must be an array of names such as [\"a\", \"b\"], not an integer"
        );
        let err = failed(&format!("file = \"{US06}\"\ncolumns = [\"speed_mph\", \"speed_mph\"]"));
        assert_eq!(
            err.to_string(),
            "<test>:2:25: `speed_mph` is listed twice in parameter `columns` of block `test` (first at <test>:2:12)"
        );
        let err = failed(&format!("file = \"{US06}\"\ninterpolation = \"previous\"\nextrapolation = \"linear\""));
        assert!(err.message.contains("extrapolation"), "{}", err.message);
        let err = failed(&format!("file = \"{US06}\"\ninterpolation = \"cubic\""));
        assert_eq!(err.kind, ModelErrorKind::BadValue);
    }
}
