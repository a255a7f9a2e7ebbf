//! The feature DSL: a small declaration form whose expressions are Rust
//! expressions, parsed with `syn`.
//!
//! ```text
//! /// Doc comment: what the feature is.
//! feature distance {
//!     param x1: point;                     // unknown 3-D geometry (base frame)
//!     param x2: point;
//!     measured d = normalize(image(x1) - image(x2));   // from the image only
//!     let c1 = cam(x1);                    // symbolic helper values
//!     let c2 = cam(x2);
//!     output y = dot(d, proj(c2.z * c1 - c1.z * c2)) / (c1.z * c2.z);
//! }
//! ```
//!
//! Items, in any order but each name defined before use:
//! - `param NAME: KIND;` with KIND `point` (3), `direction` (3) or `line`
//!   (Plücker `[u; m]`, 6), all in the base frame.
//! - `measured NAME = EXPR;` a signal computed from what the camera sees
//!   (`image(x)`, `image_line(l)`, `image_dir(u)`), held constant when
//!   differentiating.
//! - `let NAME = EXPR;` a symbolic helper.
//! - `output NAME = P / Z;` one or more rows `y_i = p_i / z_i` (a vector `P`
//!   over a scalar `Z` gives one row per component, all with depth `Z`).
//!
//! The built-in functions are listed in [`crate::model`].
use crate::error::{Error, Result};
use proc_macro2::{Span, TokenStream};
use syn::parse::{Parse, ParseStream};
use syn::{Expr, Ident, Token};

mod kw {
    syn::custom_keyword!(feature);
    syn::custom_keyword!(param);
    syn::custom_keyword!(measured);
    syn::custom_keyword!(output);
}

/// Kind of an unknown geometric parameter.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Hash)]
pub enum ParamKind {
    /// A 3-D point `x` (base frame, metres).
    Point,
    /// A 3-D direction `u` (base frame, unitless; not normalized by the generator).
    Direction,
    /// A Plücker line `[u; m]`, `m = P × u` (base frame).
    Line,
}

#[allow(clippy::len_without_is_empty)] // a kind is never empty
impl ParamKind {
    /// Number of scalar components.
    pub fn len(self) -> usize {
        match self {
            ParamKind::Point | ParamKind::Direction => 3,
            ParamKind::Line => 6,
        }
    }
    /// Name as written in the DSL.
    pub fn name(self) -> &'static str {
        match self {
            ParamKind::Point => "point",
            ParamKind::Direction => "direction",
            ParamKind::Line => "line",
        }
    }
    /// Suffixes of the components, for readable names (`x1.x`, `l.mz`).
    pub fn component_names(self) -> &'static [&'static str] {
        match self {
            ParamKind::Point | ParamKind::Direction => &["x", "y", "z"],
            ParamKind::Line => &["ux", "uy", "uz", "mx", "my", "mz"],
        }
    }
}

/// One item of a feature definition.
#[derive(Clone, Debug)]
pub enum Item {
    /// `param NAME: KIND;`
    Param {
        /// Name.
        name: Ident,
        /// Kind.
        kind: ParamKind,
    },
    /// `measured NAME = EXPR;`
    Measured {
        /// Name.
        name: Ident,
        /// How it is computed from the image.
        expr: Expr,
    },
    /// `let NAME = EXPR;`
    Let {
        /// Name.
        name: Ident,
        /// Value.
        expr: Expr,
    },
    /// `output NAME = P / Z;`
    Output {
        /// Name.
        name: Ident,
        /// Value (`P / Z` or a polynomial `P`, then `Z = 1`).
        expr: Expr,
    },
}

/// A parsed feature definition.
#[derive(Clone, Debug)]
pub struct FeatureDef {
    /// The feature's name (a Rust identifier: it names the generated module).
    pub name: Ident,
    /// The doc comment (`///` lines) above `feature`.
    pub doc: String,
    /// Items in source order.
    pub items: Vec<Item>,
}

impl Parse for FeatureDef {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        let attrs = input.call(syn::Attribute::parse_outer)?;
        let mut doc = Vec::new();
        for a in &attrs {
            if let syn::Meta::NameValue(nv) = &a.meta {
                if nv.path.is_ident("doc") {
                    if let Expr::Lit(syn::ExprLit {
                        lit: syn::Lit::Str(s),
                        ..
                    }) = &nv.value
                    {
                        doc.push(s.value().trim().to_string());
                        continue;
                    }
                }
            }
            return Err(syn::Error::new_spanned(
                a,
                "only `///` doc comments are allowed before `feature`",
            ));
        }
        input
            .parse::<kw::feature>()
            .map_err(|e| syn::Error::new(e.span(), "expected `feature NAME { ... }`"))?;
        let name: Ident = input.parse()?;
        let body;
        syn::braced!(body in input);
        let mut items = Vec::new();
        while !body.is_empty() {
            items.push(parse_item(&body)?);
        }
        if !input.is_empty() {
            return Err(input.error("unexpected tokens after the feature's closing `}`"));
        }
        Ok(FeatureDef {
            name,
            doc: doc.join("\n"),
            items,
        })
    }
}

fn parse_item(body: ParseStream) -> syn::Result<Item> {
    let la = body.lookahead1();
    let item = if la.peek(kw::param) {
        body.parse::<kw::param>()?;
        let name: Ident = body.parse()?;
        body.parse::<Token![:]>()?;
        let kind_id: Ident = body.parse()?;
        let kind = match kind_id.to_string().as_str() {
            "point" => ParamKind::Point,
            "direction" => ParamKind::Direction,
            "line" => ParamKind::Line,
            other => {
                return Err(syn::Error::new(
                    kind_id.span(),
                    format!(
                        "unknown parameter kind `{other}`: expected `point`, `direction` or `line`"
                    ),
                ))
            }
        };
        Item::Param { name, kind }
    } else if la.peek(kw::measured) {
        body.parse::<kw::measured>()?;
        let (name, expr) = parse_binding(body)?;
        Item::Measured { name, expr }
    } else if la.peek(Token![let]) {
        body.parse::<Token![let]>()?;
        let (name, expr) = parse_binding(body)?;
        Item::Let { name, expr }
    } else if la.peek(kw::output) {
        body.parse::<kw::output>()?;
        let (name, expr) = parse_binding(body)?;
        Item::Output { name, expr }
    } else {
        return Err(la.error());
    };
    body.parse::<Token![;]>()?;
    Ok(item)
}

fn parse_binding(body: ParseStream) -> syn::Result<(Ident, Expr)> {
    let name: Ident = body.parse()?;
    body.parse::<Token![=]>()?;
    let expr: Expr = body.parse()?;
    Ok((name, expr))
}

/// Parse a feature from source text. Errors carry 1-based line and column
/// relative to `src` (attach the file with [`Error::in_source`]).
pub fn parse_str(src: &str) -> Result<FeatureDef> {
    crate::limits::with_stack(|| {
        let tokens: TokenStream = src.parse().map_err(|e: proc_macro2::LexError| {
            let span = e.span();
            Error::at(span, format!("cannot tokenize the feature: {e}"))
                .help("check for unbalanced brackets or quotes")
        })?;
        parse_tokens(tokens)
    })
}

/// Parse a feature from a token stream (the inline macro's input).
///
/// # Errors
/// A located [`Error`] for bad syntax, and for brackets or operators nested
/// beyond [`crate::limits`] (checked before `syn` recurses into them).
pub fn parse_tokens(tokens: TokenStream) -> Result<FeatureDef> {
    crate::limits::with_stack(|| {
        crate::limits::check_tokens(&tokens)?;
        syn::parse2::<FeatureDef>(tokens).map_err(Error::from_syn)
    })
}

/// The span of an expression, for error messages.
pub fn span_of(e: &Expr) -> Span {
    use syn::spanned::Spanned;
    e.span()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_items_in_order() {
        let f = parse_str(
            "/// A point.\nfeature point { param x: point; let c = cam(x); output y = proj(c) / c.z; }",
        )
        .unwrap();
        assert_eq!(f.name, "point");
        assert_eq!(f.doc, "A point.");
        assert_eq!(f.items.len(), 3);
        assert!(matches!(
            f.items[0],
            Item::Param {
                kind: ParamKind::Point,
                ..
            }
        ));
    }

    #[test]
    fn syntax_error_has_line_and_column() {
        let e = parse_str("feature p {\n  param x: point\n  output y = x;\n}").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
        assert!(e.col >= 3, "{e}");
    }

    #[test]
    fn unknown_kind_is_reported_at_the_kind() {
        let e = parse_str("feature p {\n  param x: plane;\n}").unwrap_err();
        assert_eq!((e.line, e.col), (2, 12), "{e}");
        assert!(e.message.contains("plane"));
    }
}
