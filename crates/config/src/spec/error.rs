//! [`ConfigError`]: the key a config error concerns and what is wrong, and the helpers that
//! keep every message one line of bounded length.

use super::*;

/// A config error: the dotted key it concerns and what is wrong with it.
///
/// Its message is `key: reason`, one line of at most [`MAX_MESSAGE_CHARS`] characters (long
/// keys and values are shortened, control characters escaped), and already states the
/// cause; [`ConfigError::kind`] says which kind of error it is, and
/// [`std::error::Error::source`] gives the underlying error of the file system, TOML, or a
/// library crate when there is one (an error chain printer may stop at a `ConfigError`, as
/// the `sosh` binary does, so the cause is not printed twice).
#[derive(Debug, Clone)]
pub struct ConfigError {
    /// Dotted config path, e.g. `attack.vector` or `method[2].gamma`.
    pub key: String,
    /// What is wrong, typed.
    pub kind: ConfigErrorKind,
}

/// Largest input file sosh reads (config, sweep file, thresholds file, paper table, shard
/// manifest): larger files are refused before parsing, whose memory grows with the text.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Reads a UTF-8 input file once and at most [`MAX_INPUT_BYTES`] of it: a FIFO or process
/// substitution works (one read), and `/dev/zero` fails at the limit instead of filling memory.
pub fn read_input(path: &std::path::Path) -> Result<String, ConfigError> {
    use std::io::Read as _;
    let file = std::fs::File::open(path).map_err(|e| ConfigError::read(path, e))?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| ConfigError::read(path, e))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(ConfigError::too_large(path));
    }
    String::from_utf8(bytes).map_err(|_| {
        ConfigError::read(
            path,
            std::io::Error::new(std::io::ErrorKind::InvalidData, "not valid UTF-8 text"),
        )
    })
}

/// What is wrong with a config value.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum ConfigErrorKind {
    /// The file could not be read (the key is its path).
    Read(Arc<std::io::Error>),
    /// TOML that does not parse or does not fit the schema, at a line and column when known.
    Syntax {
        /// 1-based line of the error.
        line: Option<usize>,
        /// 1-based column of the error.
        column: Option<usize>,
        /// What the parser says, tidied.
        message: String,
    },
    /// A value outside what is allowed; the message says what is allowed.
    Invalid(String),
    /// The graph spec does not describe a valid graph.
    Graph(GraphError),
    /// The formation spec does not describe a valid formation.
    Formation(FormationError),
    /// A mitigation parameter outside its range.
    Mitigation(MitigationError),
    /// A detection parameter (noise, predictor, thresholds) outside its range.
    Detect(DetectError),
}

impl std::fmt::Display for ConfigErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigErrorKind::Read(e) => write!(f, "{e}"),
            ConfigErrorKind::Syntax {
                line: Some(line),
                column: Some(column),
                message,
            } => write!(f, "line {line}, column {column}: {message}"),
            ConfigErrorKind::Syntax { message, .. } => f.write_str(message),
            ConfigErrorKind::Invalid(message) => f.write_str(message),
            ConfigErrorKind::Graph(e) => write!(f, "{e}"),
            ConfigErrorKind::Formation(e) => write!(f, "{e}"),
            ConfigErrorKind::Mitigation(e) => f.write_str(&e.reason()),
            ConfigErrorKind::Detect(e) => f.write_str(&e.reason()),
        }
    }
}

impl std::fmt::Display for ConfigError {
    /// `key: reason` on one line of at most [`MAX_MESSAGE_CHARS`] characters.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&key_and_reason(&self.key, &self.kind.to_string()))
    }
}

/// Longest error message (`key: reason`), in characters: a key or value of any length, or a
/// value with line breaks, still gives one short line.
pub const MAX_MESSAGE_CHARS: usize = 360;

/// Longest value (a word of a message: a label, a number, a quoted key) kept whole in a
/// message; a longer one keeps its first [`SHOWN_CHARS`] characters and its length.
pub const MAX_VALUE_CHARS: usize = 80;

/// Characters kept of a value longer than [`MAX_VALUE_CHARS`].
pub const SHOWN_CHARS: usize = 60;

/// Longest key kept whole in a message (dotted paths, file paths).
pub(super) const MAX_KEY_CHARS: usize = 120;

/// Control characters (and the Unicode line and paragraph separators) escaped as in Rust
/// source: `\n`, `\r`, `\t`, otherwise `\u{1b}`.
pub(super) fn escape_controls(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() || matches!(c, '\u{2028}' | '\u{2029}') => {
                out.push_str(&format!("\\u{{{:x}}}", c as u32));
            }
            c => out.push(c),
        }
    }
    out
}

/// The first `keep` characters of `s` and `…(N chars)` when `s` has more than `max`.
pub(super) fn clip(s: &str, max: usize, keep: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        return s.to_string();
    }
    let head: String = s.chars().take(keep).collect();
    format!("{head}…({n} chars)")
}

/// A value fit for a one-line message: control characters escaped (`\n`, `\t`,
/// `\u{1b}`), and shortened to its first [`SHOWN_CHARS`] characters and `…(N chars)` when
/// longer than [`MAX_VALUE_CHARS`] (N counts the characters as written).
pub fn shown(value: &str) -> String {
    let n = value.chars().count();
    if n <= MAX_VALUE_CHARS {
        return escape_controls(value);
    }
    let head: String = value.chars().take(SHOWN_CHARS).collect();
    format!("{}…({n} chars)", escape_controls(&head))
}

/// A number for a message: as Rust prints it when short, else in scientific notation, so
/// `1e308` is not 309 digits.
pub fn shown_number(x: f64) -> String {
    let plain = x.to_string();
    if plain.len() <= 20 {
        plain
    } else {
        format!("{x:e}")
    }
}

/// `text` on one line of at most `max` characters: control characters escaped, every word
/// longer than [`MAX_VALUE_CHARS`] shortened as by [`shown`], and the rest cut with `…`.
pub fn one_line(text: &str, max: usize) -> String {
    let escaped = escape_controls(text);
    let words: Vec<String> = escaped
        .split(' ')
        .map(|w| clip(w, MAX_VALUE_CHARS, SHOWN_CHARS))
        .collect();
    let joined = words.join(" ");
    if joined.chars().count() <= max {
        joined
    } else {
        let head: String = joined.chars().take(max.saturating_sub(1)).collect();
        format!("{head}…")
    }
}

/// `key: reason` bounded as [`ConfigError`]'s message is.
pub fn key_and_reason(key: &str, reason: &str) -> String {
    let key = clip(&escape_controls(key), MAX_KEY_CHARS, MAX_KEY_CHARS - 20);
    let budget = MAX_MESSAGE_CHARS.saturating_sub(key.chars().count() + 2);
    format!("{key}: {}", one_line(reason, budget))
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            ConfigErrorKind::Read(e) => Some(e.as_ref()),
            ConfigErrorKind::Graph(e) => Some(e),
            ConfigErrorKind::Formation(e) => Some(e),
            ConfigErrorKind::Mitigation(e) => Some(e),
            ConfigErrorKind::Detect(e) => Some(e),
            ConfigErrorKind::Syntax { .. } | ConfigErrorKind::Invalid(_) => None,
        }
    }
}

/// Errors compare by key and message (the underlying I/O error has no equality).
impl PartialEq for ConfigError {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key && self.message() == other.message()
    }
}

impl ConfigError {
    /// A value of `key` outside what is allowed ([`ConfigErrorKind::Invalid`]).
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::with_kind(key, ConfigErrorKind::Invalid(message.into()))
    }

    /// An error about `key` of the given kind.
    pub fn with_kind(key: impl Into<String>, kind: ConfigErrorKind) -> Self {
        Self {
            key: key.into(),
            kind,
        }
    }

    /// The file at `path` is larger than [`MAX_INPUT_BYTES`].
    pub fn too_large(path: &std::path::Path) -> Self {
        Self::new(
            path.display().to_string(),
            format!(
                "larger than {} MiB, the size limit of an input file (generate large graphs with a family such as `kind = \"ring\"` instead of listing them)",
                MAX_INPUT_BYTES >> 20
            ),
        )
    }

    /// The file at `path` could not be read.
    pub fn read(path: &std::path::Path, e: std::io::Error) -> Self {
        Self::with_kind(
            path.display().to_string(),
            ConfigErrorKind::Read(Arc::new(e)),
        )
    }

    /// A mitigation parameter error of the method at `prefix` (key `prefix.name`).
    pub fn mitigation(prefix: &str, e: MitigationError) -> Self {
        Self::with_kind(
            format!("{prefix}.{}", e.name()),
            ConfigErrorKind::Mitigation(e),
        )
    }

    /// A detection parameter error of the table at `prefix` (key `prefix.name`).
    pub fn detect(prefix: &str, e: DetectError) -> Self {
        Self::with_kind(format!("{prefix}.{}", e.name()), ConfigErrorKind::Detect(e))
    }

    /// This error inside the table at `prefix` (key `prefix.key`), e.g. a scenario's.
    pub fn within(self, prefix: &str) -> Self {
        Self {
            key: format!("{prefix}.{}", self.key),
            kind: self.kind,
        }
    }

    /// The kind of error.
    pub fn kind(&self) -> &ConfigErrorKind {
        &self.kind
    }

    /// What is wrong and what is allowed: the message without the key, on one line of at
    /// most [`MAX_MESSAGE_CHARS`] characters.
    pub fn message(&self) -> String {
        one_line(&self.kind.to_string(), MAX_MESSAGE_CHARS)
    }
}

/// Names that become file or folder names: letters, digits, `_`, `-` and `.`, not starting
/// with a dot, so no name can reach outside its output folder.
/// Longest label (config name, method name, scenario label, sweep label): labels become parts
/// of file names, which most filesystems cap at 255 bytes.
pub const MAX_LABEL_CHARS: usize = 100;

/// Checks a label that becomes part of file names: letters, digits, `_ - .`, not starting
/// with `.`, at most [`MAX_LABEL_CHARS`] characters.
pub fn check_file_stem(key: &str, value: &str) -> Result<(), ConfigError> {
    if value.chars().count() > MAX_LABEL_CHARS {
        return Err(ConfigError::new(
            key,
            format!(
                "is {} characters long, at most {MAX_LABEL_CHARS} (it becomes part of file names)",
                value.chars().count()
            ),
        ));
    }
    let ok = !value.is_empty()
        && !value.starts_with('.')
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(ConfigError::new(
            key,
            format!(
                "\"{}\" is not usable in file names (allowed: letters, digits, _ - ., not starting with .)",
                shown(value)
            ),
        ))
    }
}
