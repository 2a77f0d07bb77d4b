//! Model source files and byte spans into them, for error messages.

use std::path::{Path, PathBuf};

/// Index of a file in a [`SourceMap`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FileId(pub u32);

/// A byte range in one source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Span {
    /// The file the range is in.
    pub file: FileId,
    /// Byte offset of the first byte.
    pub start: usize,
    /// Byte offset one past the last byte (`start == end` for an empty range).
    pub end: usize,
}

impl Span {
    /// The byte range `range` of `file`.
    pub fn new(file: FileId, range: std::ops::Range<usize>) -> Self {
        Span { file, start: range.start, end: range.end }
    }

    /// A sub-range of a string literal's contents: `offset..offset+len` counted inside
    /// the quotes. Exact for strings without escapes, which is what model files hold.
    pub fn inside_string(self, offset: usize, len: usize) -> Span {
        let start = (self.start + 1 + offset).min(self.end);
        Span { file: self.file, start, end: (start + len.max(1)).min(self.end.max(start + 1)) }
    }
}

/// A loaded source file.
#[derive(Debug, Clone)]
pub struct SourceFile {
    /// Path as given or resolved (shown in messages).
    pub path: PathBuf,
    /// The whole contents, as read (spans index into it).
    pub text: String,
}

/// 1-based line and column of a byte offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineCol {
    /// Line number, 1 for the first line.
    pub line: usize,
    /// Column in characters (not bytes), 1 for the first character of the line.
    pub column: usize,
}

impl SourceFile {
    /// Line and column of byte `offset` (clamped to the end of the text; an offset inside
    /// a multi-byte character counts as that character's start).
    pub fn line_col(&self, offset: usize) -> LineCol {
        let offset = self.text.floor_char_boundary(offset);
        let before = &self.text.as_bytes()[..offset];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = before.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
        let column = self.text[line_start..offset].chars().count() + 1;
        LineCol { line, column }
    }

    /// `span`'s bytes widened to whole characters, at least one when the text has one
    /// there. Spans computed inside string literals ([`Span::inside_string`]) can fall
    /// inside a multi-byte character when the string holds escapes; the snippet of an
    /// error must not cut one.
    pub fn char_range(&self, span: Span) -> std::ops::Range<usize> {
        let start = self.text.floor_char_boundary(span.start);
        let end = self.text.ceil_char_boundary(span.end.max(span.start + 1)).max(start);
        start..end
    }
}

/// All files a model was loaded from (the main file and its subsystems).
#[derive(Debug, Clone, Default)]
pub struct SourceMap {
    files: Vec<SourceFile>,
}

impl SourceMap {
    /// Add a file and return its id; ids count up from 0 in the order files are added.
    /// A path already present is added again (look it up with [`SourceMap::find`] first).
    pub fn add(&mut self, path: &Path, text: String) -> FileId {
        self.files.push(SourceFile { path: path.to_path_buf(), text });
        FileId(self.files.len() as u32 - 1)
    }

    /// The file behind `id`; panics if `id` is out of range (an id from another map).
    pub fn file(&self, id: FileId) -> &SourceFile {
        &self.files[id.0 as usize]
    }

    /// The id of the file added with exactly this path (no canonicalisation), if any.
    pub fn find(&self, path: &Path) -> Option<FileId> {
        self.files.iter().position(|f| f.path == path).map(|i| FileId(i as u32))
    }

    /// `path:line:column` of a span's start.
    pub fn location(&self, span: Span) -> String {
        let file = self.file(span.file);
        let lc = file.line_col(span.start);
        format!("{}:{}:{}", file.path.display(), lc.line, lc.column)
    }
}
