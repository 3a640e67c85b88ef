//! Arithmetic expressions for user-defined plants (split into modules in the next commit).

mod parse;

pub(crate) use parse::excerpt;
pub use parse::*;
