//! [`ConfigError`] and the locating of an error in the source text (line, column) with the
//! hints added to the TOML parser's messages.

/// A configuration error. Its `Display` is one line naming the file (or `--set`) and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{origin}: cannot read the file: {message}")]
    Read { origin: String, message: String },
    /// The text is not valid TOML.
    #[error("{origin}: TOML syntax error at line {line}, column {column}: {message}")]
    Syntax {
        origin: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// A malformed `--set` argument, or one naming an unknown section or key.
    #[error("--set `{arg}`: {message}")]
    Override { arg: String, message: String },
    /// An unknown key or a value of the wrong type (`key` is the path, e.g. `scenario.uavs`).
    #[error("{origin}{}: {key}: {message}", fmt_location(.location))]
    Key {
        origin: String,
        /// 1-based (line, column) in the file, when known.
        location: Option<(usize, usize)>,
        key: String,
        message: String,
    },
    /// A value out of range or inconsistent with another; `keys` are the keys involved.
    #[error("{origin}: {message}")]
    Invalid {
        origin: String,
        keys: Vec<String>,
        message: String,
    },
}

fn fmt_location(location: &Option<(usize, usize)>) -> String {
    match location {
        Some((line, column)) => format!(", line {line}, column {column}"),
        None => String::new(),
    }
}

/// Collapses a possibly multi-line message into one line.
pub(super) fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// 1-based (line, column) of a byte offset; the column counts characters.
pub(super) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Adds the integer range to the TOML parser's message about a too large integer.
pub(super) fn integer_range_hint(message: String) -> String {
    if message.contains("too large") {
        format!("{message} (integer keys take 0..={})", i64::MAX)
    } else {
        message
    }
}

/// `section.key` of a deserialization error path, if it has both.
pub(super) fn section_key(segments: &[serde_path_to_error::Segment]) -> Option<String> {
    use serde_path_to_error::Segment;
    match segments {
        [Segment::Map { key: s }, Segment::Map { key: k }, ..] => Some(format!("{s}.{k}")),
        _ => None,
    }
}

/// Best-effort 1-based (line, column) of a key path in the source text.
pub(super) fn locate(
    text: &str,
    segments: &[serde_path_to_error::Segment],
    at_key: bool,
) -> Option<(usize, usize)> {
    use serde_path_to_error::Segment;
    use toml::de::{DeTable, DeValue};
    let root = DeTable::parse(text).ok()?;
    let mut span = None;
    let root_value = DeValue::Table(root.into_inner());
    let mut node = &root_value;
    for (i, segment) in segments.iter().enumerate() {
        let last = i + 1 == segments.len();
        let next = match segment {
            Segment::Map { key } => {
                let Some((k, v)) = node
                    .as_table()
                    .and_then(|t| t.iter().find(|(k, _)| k.get_ref() == key))
                else {
                    break;
                };
                span = Some(if last && at_key { k.span() } else { v.span() });
                v
            }
            Segment::Seq { index } => {
                let Some(v) = node.get(*index) else { break };
                span = Some(v.span());
                v
            }
            _ => break,
        };
        node = next.get_ref();
    }
    span.map(|s| line_col(text, s.start))
}
