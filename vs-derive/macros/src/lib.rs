//! Inline feature definitions: the same DSL as the `.vs` files, inside a crate.
//!
//! ```ignore
//! vs_macros::feature! {
//!     /// Midpoint of two unknown points, in pixels.
//!     feature midpoint {
//!         param x1: point;
//!         param x2: point;
//!         let c1 = cam(x1);
//!         let c2 = cam(x2);
//!         output y = (proj(c1) * c2.z + proj(c2) * c1.z) / (2 * c1.z * c2.z);
//!     }
//! }
//! // expands to `pub mod midpoint { ... }` implementing `vs_runtime::feature::Feature`
//! ```
//! Errors point at the offending tokens, as compiler errors.
#![forbid(unsafe_code)]
#![allow(clippy::result_large_err)] // the generator error is cold-path only

use proc_macro::TokenStream;

fn expand(input: TokenStream, runtime: Option<&str>) -> TokenStream {
    let input = proc_macro2::TokenStream::from(input);
    let result = vs_derive::dsl::parse_tokens(input).and_then(|def| {
        let c = vs_derive::compile::compile(vs_derive::analyze_def(&def)?)?;
        let rt = runtime
            .map(vs_derive::codegen::module::RuntimePath::parse)
            .transpose()?;
        Ok(vs_derive::codegen::module::module_tokens(&c, rt.as_ref()))
    });
    match result {
        Ok(t) => t.into(),
        Err(e) => {
            let span = e.span.unwrap_or_else(proc_macro2::Span::call_site);
            let msg = match &e.help {
                Some(h) => format!("{}\nhelp: {h}", e.message),
                None => e.message.clone(),
            };
            syn::Error::new(span, msg).to_compile_error().into()
        }
    }
}

/// Define a feature inline; the module implements `::vs_runtime::feature::Feature`.
#[proc_macro]
pub fn feature(input: TokenStream) -> TokenStream {
    expand(input, Some("::vs_runtime"))
}

/// Define a feature inline without the runtime trait (no dependency on `vs_runtime`).
#[proc_macro]
pub fn feature_standalone(input: TokenStream) -> TokenStream {
    expand(input, None)
}
