//! The model file as a tree of values that remember where they were written.
//!
//! The TOML text is read once into this tree (every key and value with its byte span);
//! the loader and the blocks work on it, so blocks never see TOML syntax, and every
//! error can point at the exact place in the file.

use indexmap::IndexMap;
use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use std::fmt;

use crate::source::{FileId, Span};

/// A value and the span it was written at.
#[derive(Debug, Clone, PartialEq)]
pub struct Spanned<T> {
    /// What was written.
    pub value: T,
    /// Where it was written, in bytes of the file (the root table spans the whole file).
    pub span: Span,
}

impl<T> Spanned<T> {
    /// `value` as written at `span`.
    pub fn new(value: T, span: Span) -> Self {
        Spanned { value, span }
    }
}

/// A table: keys (with their spans) to values, in file order.
pub type Table = IndexMap<String, (Span, Spanned<Value>)>;

/// A TOML value, its array elements and table entries spanned.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `true` or `false`.
    Bool(bool),
    /// A number written without a fraction or exponent (`3`, `-7`), as TOML reads it.
    Integer(i64),
    /// A number with a fraction or exponent (`2.5`, `1e-3`, `inf`, `nan`).
    Float(f64),
    /// A string: a quantity with units (`"800 rpm"`), an expression, a name or a path.
    String(String),
    /// An array, each element with its own span.
    Array(Vec<Spanned<Value>>),
    /// A table or inline table, keys in file order.
    Table(Table),
}

impl Value {
    /// What kind of value this is, for messages ("a string", "a table").
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Bool(_) => "a boolean",
            Value::Integer(_) => "an integer",
            Value::Float(_) => "a number",
            Value::String(_) => "a string",
            Value::Array(_) => "an array",
            Value::Table(_) => "a table",
        }
    }

    /// The table, if this is one.
    pub fn as_table(&self) -> Option<&Table> {
        match self {
            Value::Table(t) => Some(t),
            _ => None,
        }
    }

    /// The string, if this is one.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => Some(s),
            _ => None,
        }
    }

    /// The number, if this is an integer or a float (an integer beyond 2^53 is rounded).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Integer(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }
}

/// Values made in Rust (a [`ModelBuilder`](crate::model::ModelBuilder)'s parameters) are
/// spanned where the builder writes them; until then their spans are empty.
fn unspanned(value: Value) -> Spanned<Value> {
    Spanned::new(value, Span::new(FileId(0), 0..0))
}

impl From<f64> for Value {
    fn from(x: f64) -> Self {
        Value::Float(x)
    }
}

impl From<i64> for Value {
    fn from(i: i64) -> Self {
        Value::Integer(i)
    }
}

impl From<bool> for Value {
    fn from(b: bool) -> Self {
        Value::Bool(b)
    }
}

impl From<&str> for Value {
    fn from(s: &str) -> Self {
        Value::String(s.to_string())
    }
}

impl<T: Into<Value>> From<Vec<T>> for Value {
    fn from(items: Vec<T>) -> Self {
        Value::Array(items.into_iter().map(|item| unspanned(item.into())).collect())
    }
}

impl Value {
    /// A table of these entries, in order (an inline table in a model file).
    pub fn table<K: Into<String>, V: Into<Value>>(entries: impl IntoIterator<Item = (K, V)>) -> Self {
        let empty = Span::new(FileId(0), 0..0);
        Value::Table(entries.into_iter().map(|(k, v)| (k.into(), (empty, unspanned(v.into())))).collect())
    }
}

/// Parse TOML text into a spanned value tree.
pub fn parse_toml(file: FileId, text: &str) -> Result<Spanned<Value>, (String, Option<Span>)> {
    let raw: toml::Spanned<RawValue> = toml::from_str(text).map_err(|e| {
        let span = e.span().map(|r| Span::new(file, r));
        (e.message().to_string(), span)
    })?;
    Ok(raw.into_inner_with(file, 0..text.len()))
}

/// Intermediate form produced by serde: nested `toml::Spanned`s, converted to
/// [`Spanned<Value>`] with the file id attached.
enum RawValue {
    Bool(bool),
    Integer(i64),
    Float(f64),
    String(String),
    Array(Vec<toml::Spanned<RawValue>>),
    Table(Vec<(toml::Spanned<String>, toml::Spanned<RawValue>)>),
}

trait IntoSpanned {
    fn into_inner_with(self, file: FileId, whole: std::ops::Range<usize>) -> Spanned<Value>;
}

impl IntoSpanned for toml::Spanned<RawValue> {
    fn into_inner_with(self, file: FileId, whole: std::ops::Range<usize>) -> Spanned<Value> {
        let mut range = self.span();
        if range.start == 0 && range.end == 0 {
            range = whole;
        }
        let span = Span::new(file, range.clone());
        let value = match self.into_inner() {
            RawValue::Bool(b) => Value::Bool(b),
            RawValue::Integer(i) => Value::Integer(i),
            RawValue::Float(f) => Value::Float(f),
            RawValue::String(s) => Value::String(s),
            RawValue::Array(items) => {
                Value::Array(items.into_iter().map(|v| v.into_inner_with(file, range.clone())).collect())
            }
            RawValue::Table(entries) => {
                let mut table = Table::new();
                for (k, v) in entries {
                    let key_span = Span::new(file, k.span());
                    let v = v.into_inner_with(file, range.clone());
                    table.insert(k.into_inner(), (key_span, v));
                }
                Value::Table(table)
            }
        };
        Spanned { value, span }
    }
}

impl<'de> Deserialize<'de> for RawValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a TOML value")
            }
            fn visit_bool<E: de::Error>(self, b: bool) -> Result<RawValue, E> {
                Ok(RawValue::Bool(b))
            }
            fn visit_i64<E: de::Error>(self, i: i64) -> Result<RawValue, E> {
                Ok(RawValue::Integer(i))
            }
            fn visit_u64<E: de::Error>(self, i: u64) -> Result<RawValue, E> {
                i64::try_from(i).map(RawValue::Integer).map_err(|_| E::custom("integer out of range"))
            }
            fn visit_f64<E: de::Error>(self, f: f64) -> Result<RawValue, E> {
                Ok(RawValue::Float(f))
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<RawValue, E> {
                Ok(RawValue::String(s.to_string()))
            }
            fn visit_string<E: de::Error>(self, s: String) -> Result<RawValue, E> {
                Ok(RawValue::String(s))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawValue, A::Error> {
                let mut items = Vec::new();
                while let Some(item) = seq.next_element::<toml::Spanned<RawValue>>()? {
                    items.push(item);
                }
                Ok(RawValue::Array(items))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawValue, A::Error> {
                let mut entries = Vec::new();
                while let Some(key) = map.next_key::<toml::Spanned<String>>()? {
                    let value = map.next_value::<toml::Spanned<RawValue>>()?;
                    entries.push((key, value));
                }
                Ok(RawValue::Table(entries))
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_point_at_values() {
        let text = "[a]\nx = \"5 mm\"\ny = [1, 2.5]\n";
        let v = parse_toml(FileId(0), text).unwrap();
        let a = &v.value.as_table().unwrap()["a"].1;
        let (kspan, x) = &a.value.as_table().unwrap()["x"];
        assert_eq!(&text[kspan.start..kspan.end], "x");
        assert_eq!(&text[x.span.start..x.span.end], "\"5 mm\"");
        let (_, y) = &a.value.as_table().unwrap()["y"];
        match &y.value {
            Value::Array(items) => assert_eq!(&text[items[1].span.start..items[1].span.end], "2.5"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn syntax_error_has_span() {
        let (msg, span) = parse_toml(FileId(0), "[a]\nx = = 3\n").unwrap_err();
        assert!(!msg.is_empty());
        assert!(span.is_some());
    }
}
