//! Line layout of generated Rust: expressions and lists that are written on one
//! line when they fit in [`MARGIN`] columns and broken otherwise.
//!
//! Rules (close to `rustfmt` and `prettyplease`, which the generated code was
//! formatted with before; writing it directly costs no parse):
//! * a chain of operators of one precedence (`a + b - c`, `a * b / c`) is filled:
//!   operands stay on the line while they fit, the next one goes on a new line
//!   that starts with its operator, indented 4 more than the line the chain starts
//!   on;
//! * parentheses and calls break inside (the chain they hold continues 4 deeper than
//!   the line they open on);
//! * a list (`[a, b]`, `(a, b)`, parameters) that does not fit puts one item per
//!   line, indented 4 more, each followed by a comma.
//!
//! Output depends only on the input, so it is deterministic.
use std::borrow::Cow;

/// Right margin: a line is kept whole while it is at most this many columns.
pub const MARGIN: usize = 89;

/// A piece of code and how it may be broken across lines.
#[derive(Clone, Debug)]
pub enum Doc {
    /// Text that is never broken (an identifier, an index, a literal).
    Text(String),
    /// `first op₁ x₁ op₂ x₂ …`, each `op` with its spaces (e.g. `" + "`).
    Chain(Box<Doc>, Vec<(&'static str, Doc)>),
    /// `open inner close`, e.g. parentheses or a call.
    Wrap(&'static str, Box<Doc>, &'static str),
    /// `op x`, e.g. a negation or a struct field `y: x`.
    Prefix(Cow<'static, str>, Box<Doc>),
    /// `open item, item close`, one item per line when broken.
    List(&'static str, Vec<Doc>, &'static str),
    /// A list that is always broken, e.g. the fields of a struct literal.
    Block(&'static str, Vec<Doc>, &'static str),
}

impl Doc {
    /// Text.
    pub fn text(s: impl Into<String>) -> Doc {
        Doc::Text(s.into())
    }

    /// Width on one line.
    pub fn width(&self) -> usize {
        match self {
            Doc::Text(s) => s.chars().count(),
            Doc::Chain(a, rest) => {
                a.width()
                    + rest
                        .iter()
                        .map(|(op, x)| op.len() + x.width())
                        .sum::<usize>()
            }
            Doc::Wrap(o, x, c) => o.len() + x.width() + c.len(),
            Doc::Prefix(o, x) => o.len() + x.width(),
            Doc::List(o, items, c) => {
                o.len()
                    + c.len()
                    + items.iter().map(Doc::width).sum::<usize>()
                    + 2 * items.len().saturating_sub(1)
            }
            Doc::Block(..) => usize::MAX / 2,
        }
    }

    /// The one-line form, as a string.
    pub fn flat_string(&self) -> String {
        let mut s = String::new();
        self.flat(&mut s);
        s
    }

    /// The one-line form, appended to `out`.
    pub fn flat(&self, out: &mut String) {
        match self {
            Doc::Text(s) => out.push_str(s),
            Doc::Chain(a, rest) => {
                a.flat(out);
                for (op, x) in rest {
                    out.push_str(op);
                    x.flat(out);
                }
            }
            Doc::Wrap(o, x, c) => {
                out.push_str(o);
                x.flat(out);
                out.push_str(c);
            }
            Doc::Prefix(o, x) => {
                out.push_str(o);
                x.flat(out);
            }
            Doc::List(o, items, c) | Doc::Block(o, items, c) => {
                out.push_str(o);
                for (i, x) in items.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    x.flat(out);
                }
                out.push_str(c);
            }
        }
    }
}

/// Text being laid out: lines with their indentation.
#[derive(Default)]
pub struct Writer {
    out: String,
    /// Column after the last character written on the current line.
    col: usize,
}

impl Writer {
    /// An empty writer.
    pub fn new() -> Writer {
        Writer::default()
    }

    /// The text written so far.
    pub fn finish(self) -> String {
        self.out
    }

    /// Append text to the current line.
    pub fn push(&mut self, s: &str) {
        self.out.push_str(s);
        self.col += s.chars().count();
    }

    /// End the line and start the next one at `indent`.
    pub fn newline(&mut self, indent: usize) {
        self.out.push('\n');
        self.out.extend(std::iter::repeat_n(' ', indent));
        self.col = indent;
    }

    /// Append whole lines (text ending with a newline).
    pub fn out_str(&mut self, s: &str) {
        self.out.push_str(s);
        self.col = 0;
    }

    /// A whole line at `indent` (text without a newline), then a newline.
    pub fn line(&mut self, indent: usize, s: &str) {
        self.out.extend(std::iter::repeat_n(' ', indent));
        self.out.push_str(s);
        self.out.push('\n');
        self.col = 0;
    }

    /// `///` lines of a doc text at `indent` (a line per line of `text`; a carriage
    /// return, which a doc comment may not hold, becomes a space).
    pub fn doc(&mut self, indent: usize, text: &str) {
        for l in text.replace('\r', " ").lines() {
            if l.is_empty() {
                self.line(indent, "///");
            } else {
                self.line(indent, &format!("/// {l}"));
            }
        }
    }

    /// Write `d` from the current column; `indent` is the indentation of the line it
    /// starts on (continuation lines go 4 deeper), `trail` the width of what must
    /// follow it on its last line (a `;`, a `,`, closing brackets).
    pub fn doc_at(&mut self, d: &Doc, indent: usize, trail: usize) {
        let width = d.width();
        if self.col + width + trail <= MARGIN {
            d.flat(&mut self.out);
            self.col += width;
            return;
        }
        match d {
            Doc::Text(s) => self.push(s),
            Doc::Chain(a, rest) => {
                self.doc_at(a, indent, 0);
                let cont = indent + 4;
                for (i, (op, x)) in rest.iter().enumerate() {
                    let t = if i + 1 == rest.len() { trail } else { 0 };
                    if self.col + op.len() + x.width() + t <= MARGIN {
                        self.push(op);
                    } else {
                        self.newline(cont);
                        self.push(op.trim_start());
                    }
                    self.doc_at(x, cont, t);
                }
            }
            Doc::Wrap(o, x, c) => {
                self.push(o);
                self.doc_at(x, indent, trail + c.len());
                self.push(c);
            }
            Doc::Prefix(o, x) => {
                self.push(o);
                self.doc_at(x, indent, trail);
            }
            Doc::List(o, items, c) | Doc::Block(o, items, c) => {
                self.push(o);
                for x in items {
                    self.newline(indent + 4);
                    self.doc_at(x, indent + 4, 1);
                    self.push(",");
                }
                self.newline(indent);
                self.push(c);
            }
        }
    }

    /// A statement: `head`, then `d`, then `tail`, at `indent`, and a newline.
    pub fn stmt(&mut self, indent: usize, head: &str, d: &Doc, tail: &str) {
        self.out.extend(std::iter::repeat_n(' ', indent));
        self.col = indent;
        self.push(head);
        self.doc_at(d, indent, tail.chars().count());
        self.push(tail);
        self.out.push('\n');
        self.col = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: &str) -> Doc {
        Doc::text(s)
    }

    #[test]
    fn short_code_stays_on_one_line_and_long_code_breaks_within_the_margin() {
        let sum = Doc::Chain(
            Box::new(t("a")),
            vec![
                (" + ", t("b")),
                (" - ", Doc::Wrap("(", Box::new(t("c * d")), ")")),
            ],
        );
        let mut w = Writer::new();
        w.stmt(8, "let t0 = ", &sum, ";");
        assert_eq!(w.finish(), "        let t0 = a + b - (c * d);\n");
        // 30 terms of 8 columns do not fit: filled lines, each within the margin
        let long = Doc::Chain(
            Box::new(t("x[0][0]")),
            (1..30).map(|_| (" + ", t("y[1][1]"))).collect(),
        );
        let list = Doc::List("[", vec![long.clone(), t("z")], "]");
        let mut w = Writer::new();
        w.stmt(8, "", &list, "");
        let s = w.finish();
        let flat = list.flat_string();
        assert!(s.lines().all(|l| l.chars().count() <= MARGIN), "{s}");
        assert!(s.lines().count() > 3, "{s}");
        // the same code, only laid out: equal without whitespace
        let squeeze = |s: &str| s.replace([' ', '\n', ','], "");
        assert_eq!(squeeze(&s), squeeze(&flat));
        assert!(
            s.starts_with("        [\n            x[0][0] + y[1][1]"),
            "{s}"
        );
        assert!(s.ends_with("            z,\n        ]\n"), "{s}");
    }

    #[test]
    fn doc_text_becomes_doc_comment_lines() {
        let mut w = Writer::new();
        w.doc(4, "first\n\n second\rthird");
        assert_eq!(
            w.finish(),
            "    /// first\n    ///\n    ///  second third\n"
        );
    }
}
