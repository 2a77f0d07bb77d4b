//! The connection strings of `[connections]`: `"a.out -> b.in, c.in"` (signal, with
//! fan-out) and `"a.flange -- b.flange"` (mechanical).

/// `block.port` with byte offsets into the connection string.
#[derive(Debug, Clone, PartialEq)]
pub struct EndpointText {
    /// The text before the last `.`: a block or subsystem instance of the same file.
    pub block: String,
    /// The text after the last `.`.
    pub port: String,
    /// Byte offset of `block.port` (trimmed) in the connection string.
    pub offset: usize,
    /// Its length in bytes.
    pub len: usize,
}

/// One connection string, parsed but not resolved.
#[derive(Debug, Clone, PartialEq)]
pub enum ConnectionText {
    /// `from -> to[0], to[1], ...`.
    Signal {
        /// The output.
        from: EndpointText,
        /// The inputs it drives, at least one.
        to: Vec<EndpointText>,
    },
    /// `a -- b`.
    Flange {
        /// The flange before `--`.
        a: EndpointText,
        /// The flange after `--`.
        b: EndpointText,
    },
}

/// A syntax error at a byte range of the connection string.
#[derive(Debug, Clone, PartialEq)]
pub struct ConnectionSyntaxError {
    /// Byte offset of the bad part in the connection string.
    pub offset: usize,
    /// Its length in bytes (the whole string when no part can be blamed).
    pub len: usize,
    /// What is wrong, for the error message.
    pub message: String,
}

/// Parse one connection string of `[connections]`: `a.out -> b.in, c.in` or
/// `a.flange -- b.flange`. Names may hold letters, digits, `_`, `-` and `/`.
pub fn parse_connection(text: &str) -> Result<ConnectionText, ConnectionSyntaxError> {
    let (arrow, is_signal) = match (text.find("->"), text.find("--")) {
        (Some(i), None) => (i, true),
        (None, Some(i)) => (i, false),
        (Some(_), Some(_)) => {
            return Err(ConnectionSyntaxError {
                offset: 0,
                len: text.len(),
                message: "a connection is either a signal (`->`) or a flange link (`--`), not both".into(),
            })
        }
        (None, None) => {
            return Err(ConnectionSyntaxError {
                offset: 0,
                len: text.len(),
                message: "expected `a.out -> b.in` (signal) or `a.flange -- b.flange` (mechanical)".into(),
            })
        }
    };
    let left = endpoint(text, 0, arrow)?;
    let rest_start = arrow + 2;
    if is_signal {
        let mut to = Vec::new();
        let mut start = rest_start;
        for piece in text[rest_start..].split(',') {
            to.push(endpoint(text, start, start + piece.len())?);
            start += piece.len() + 1;
        }
        Ok(ConnectionText::Signal { from: left, to })
    } else {
        let b = endpoint(text, rest_start, text.len())?;
        Ok(ConnectionText::Flange { a: left, b })
    }
}

fn endpoint(text: &str, start: usize, end: usize) -> Result<EndpointText, ConnectionSyntaxError> {
    let raw = &text[start..end];
    let trimmed = raw.trim();
    let offset = start + (raw.len() - raw.trim_start().len());
    let err = |message: String| ConnectionSyntaxError { offset, len: trimmed.len().max(1), message };
    if trimmed.is_empty() {
        return Err(err("missing `block.port`".into()));
    }
    let Some(dot) = trimmed.rfind('.') else {
        return Err(err(format!("`{trimmed}` should be `block.port`")));
    };
    let (block, port) = (&trimmed[..dot], &trimmed[dot + 1..]);
    let valid = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_alphanumeric() || c == '_' || c == '/' || c == '-');
    if !valid(block) || !valid(port) {
        return Err(err(format!(
            "`{trimmed}` should be `block.port` (letters, digits, `_` and `-`; `/` between an instance and its block)"
        )));
    }
    Ok(EndpointText { block: block.to_string(), port: port.to_string(), offset, len: trimmed.len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signal_with_fanout() {
        let c = parse_connection("a.out -> b.in, c.in2").unwrap();
        let ConnectionText::Signal { from, to } = c else { panic!() };
        assert_eq!((from.block.as_str(), from.port.as_str()), ("a", "out"));
        assert_eq!(to.len(), 2);
        assert_eq!(to[1].block, "c");
        assert_eq!(&"a.out -> b.in, c.in2"[to[1].offset..to[1].offset + to[1].len], "c.in2");
    }

    #[test]
    fn flange() {
        let c = parse_connection("engine.flange -- clutch.flange_a").unwrap();
        assert!(matches!(c, ConnectionText::Flange { .. }));
    }

    #[test]
    fn errors_point_at_the_bad_part() {
        let e = parse_connection("a.out -> bin").unwrap_err();
        assert_eq!(e.offset, 9);
        assert!(parse_connection("a.out b.in").is_err());
        assert!(parse_connection("a.out -> ").is_err());
        assert!(parse_connection("a.out -> b.in,").is_err());
    }
}
