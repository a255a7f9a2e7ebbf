//! Errors with a source location: `file:line:col: what is wrong`, then what to do.
use proc_macro2::Span;
use std::fmt;
use std::path::PathBuf;

/// A generator error, located in the feature source.
///
/// `Display` renders it like rustc: `file:line:col: error: message`, the
/// offending source line with a caret, and a `help:` line saying what to do.
#[derive(Clone, Debug)]
pub struct Error {
    /// The feature file, when the source came from a file.
    pub file: Option<PathBuf>,
    /// 1-based line (0 when unknown).
    pub line: usize,
    /// 1-based column (0 when unknown).
    pub col: usize,
    /// What is wrong.
    pub message: String,
    /// What to do about it.
    pub help: Option<String>,
    /// The source line, for the caret display.
    pub source_line: Option<String>,
    /// The span, for `compile_error!` in the inline macro.
    pub span: Option<Span>,
}

/// An [`Error`] without its span (the inline macro's), which can cross threads
/// ([`crate::limits::parallel_map`]).
pub(crate) struct Detached {
    file: Option<PathBuf>,
    line: usize,
    col: usize,
    message: String,
    help: Option<String>,
    source_line: Option<String>,
}

impl From<Detached> for Error {
    fn from(d: Detached) -> Error {
        Error {
            file: d.file,
            line: d.line,
            col: d.col,
            message: d.message,
            help: d.help,
            source_line: d.source_line,
            span: None,
        }
    }
}

impl Error {
    /// This error without its span, to send to another thread.
    pub(crate) fn detach(self) -> Detached {
        Detached {
            file: self.file,
            line: self.line,
            col: self.col,
            message: self.message,
            help: self.help,
            source_line: self.source_line,
        }
    }

    /// An error at `span` with a message.
    pub fn at(span: Span, message: impl Into<String>) -> Error {
        let start = span.start();
        Error {
            file: None,
            line: start.line,
            col: start.column + 1,
            message: message.into(),
            help: None,
            source_line: None,
            span: Some(span),
        }
    }
    /// An error without a location (e.g. an I/O failure).
    pub fn plain(message: impl Into<String>) -> Error {
        Error {
            file: None,
            line: 0,
            col: 0,
            message: message.into(),
            help: None,
            source_line: None,
            span: None,
        }
    }
    /// Add a `help:` line.
    pub fn help(mut self, help: impl Into<String>) -> Error {
        self.help = Some(help.into());
        self
    }
    /// Attach the file name and source text (for the caret display).
    pub fn in_source(mut self, file: Option<PathBuf>, source: &str) -> Error {
        if self.file.is_none() {
            self.file = file;
        }
        if self.line > 0 {
            self.source_line = source.lines().nth(self.line - 1).map(str::to_owned);
        }
        self
    }
    /// Convert a `syn` parse error.
    pub fn from_syn(e: syn::Error) -> Error {
        Error::at(e.span(), e.to_string())
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self
            .file
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "<feature>".into());
        if self.line > 0 {
            writeln!(
                f,
                "{file}:{}:{}: error: {}",
                self.line, self.col, self.message
            )?;
        } else {
            writeln!(f, "{file}: error: {}", self.message)?;
        }
        if let Some(src) = &self.source_line {
            let no = self.line.to_string();
            writeln!(f, "{} |", " ".repeat(no.len()))?;
            writeln!(f, "{no} | {src}")?;
            writeln!(
                f,
                "{} | {}^",
                " ".repeat(no.len()),
                " ".repeat(self.col.saturating_sub(1))
            )?;
        }
        if let Some(h) = &self.help {
            writeln!(f, "  = help: {h}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Error {}

/// Result with the generator's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
