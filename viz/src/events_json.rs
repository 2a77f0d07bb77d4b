//! The event log as JSON lines (`blocksim run --events-json FILE`), written as the run
//! produces it: one object per event, then one for the run's end.
//!
//! ```text
//! {"t":0.520084025,"block":"clutch","cause":"zero_crossing","zero_crossing":"slip","direction":"falling",
//!  "mode_before":"slipping (a faster)","mode_after":"locked","message":"locked (slip ...)"}
//! {"end":"completed"}
//! ```
//!
//! `zero_crossing` and `direction` are there for zero-crossing events only; `mode_before`
//! and `mode_after` are `null` for blocks without named modes. A failed run ends with
//! `{"end":"failed","t":...,"message":...}`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use blocksim_engine::{Direction, EventKind, EventRecord, RunEnd, RunInfo, Sink};
use serde_json::{json, Value};

/// Writes every event as one JSON object per line.
pub struct EventsJsonSink<W: Write> {
    out: W,
    path: Option<PathBuf>,
}

impl EventsJsonSink<BufWriter<File>> {
    /// A sink writing to a new file at `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(EventsJsonSink { out: BufWriter::new(File::create(path)?), path: Some(path.to_path_buf()) })
    }
}

impl<W: Write> EventsJsonSink<W> {
    /// A sink writing to `out`.
    pub fn new(out: W) -> Self {
        EventsJsonSink { out, path: None }
    }

    /// What was written.
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// One event as its JSON object.
pub fn event_json(event: &EventRecord) -> Value {
    let mut object = json!({
        "t": event.t,
        "block": event.block,
        "cause": event.cause.kind(),
        "mode_before": event.mode_before,
        "mode_after": event.mode_after,
        "message": event.message,
    });
    if let EventKind::ZeroCrossing { name, direction } = &event.cause {
        object["zero_crossing"] = json!(name);
        object["direction"] = json!(match direction {
            Direction::Rising => "rising",
            Direction::Falling => "falling",
            Direction::Both => "both",
        });
    }
    object
}

impl<W: Write> Sink for EventsJsonSink<W> {
    fn begin(&mut self, _info: &RunInfo) -> std::io::Result<()> {
        Ok(())
    }

    fn sample(&mut self, _t: f64, _values: &[f64]) -> std::io::Result<()> {
        Ok(())
    }

    fn event(&mut self, event: &EventRecord) -> std::io::Result<()> {
        writeln!(self.out, "{}", event_json(event))
    }

    fn end(&mut self, end: &RunEnd) -> std::io::Result<()> {
        let last = match end {
            RunEnd::Completed => json!({ "end": "completed" }),
            RunEnd::Failed { t, message } => json!({ "end": "failed", "t": t, "message": message }),
        };
        writeln!(self.out, "{last}")?;
        self.out.flush()
    }

    fn describe(&self) -> String {
        match &self.path {
            Some(p) => format!("event file {}", p.display()),
            None => "event output".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_object_per_event_and_the_end() {
        let mut sink = EventsJsonSink::new(Vec::new());
        let event = EventRecord {
            t: 0.5,
            block: "clutch".into(),
            cause: EventKind::ZeroCrossing { name: "slip".into(), direction: Direction::Falling },
            mode_before: Some("slipping (a faster)".into()),
            mode_after: Some("locked".into()),
            message: "locked \"now\"".into(),
        };
        sink.event(&event).unwrap();
        sink.event(&EventRecord { cause: EventKind::TimeEvent, mode_before: None, mode_after: None, ..event }).unwrap();
        sink.end(&RunEnd::Failed { t: 1.0, message: "chattering".into() }).unwrap();
        let text = String::from_utf8(sink.into_inner()).unwrap();
        let lines: Vec<Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0]["zero_crossing"], "slip");
        assert_eq!(lines[0]["direction"], "falling");
        assert_eq!(lines[0]["mode_after"], "locked");
        assert_eq!(lines[0]["message"], "locked \"now\"");
        assert_eq!(lines[1]["cause"], "time_event");
        assert!(lines[1]["mode_before"].is_null() && lines[1].get("zero_crossing").is_none());
        assert_eq!(lines[2]["end"], "failed");
    }
}
