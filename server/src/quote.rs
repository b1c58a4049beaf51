//! Bounded quoting of client text in error messages: a reply or a gRPC status quotes
//! at most a short prefix of a bad value, never the whole of it.
//!
//! Errors from serde and from the job kinds quote the values they refuse; [`bound_quotes`]
//! cuts every such quotation, so a 1 MB bad value cannot make a 1 MB error.

use std::borrow::Cow;

/// The most bytes of one quoted value an error message keeps.
pub const QUOTED_BYTES: usize = 64;
/// The most bytes of a whole error message.
pub const MESSAGE_BYTES: usize = 1024;

/// `text` cut to at most `max_bytes` (on a character boundary), with `…` and the
/// full length appended when cut.
pub fn prefix(text: &str, max_bytes: usize) -> Cow<'_, str> {
    match text.len() <= max_bytes {
        true => Cow::Borrowed(text),
        false => Cow::Owned(format!("{}… ({} bytes)", cut(text, max_bytes), text.len())),
    }
}

/// The longest prefix of `text` of at most `max_bytes` that ends on a character boundary.
pub fn cut(text: &str, max_bytes: usize) -> &str {
    let end = (0..=max_bytes.min(text.len())).rev().find(|&end| text.is_char_boundary(end)).unwrap_or(0);
    &text[..end]
}

/// `message` with every quotation (between backticks or double quotes) and every
/// unquoted run of digits cut to [`QUOTED_BYTES`], and the whole cut to
/// [`MESSAGE_BYTES`]; each cut names the length of what it cut, in bytes.
pub fn bound_quotes(message: &str) -> Cow<'_, str> {
    if message.len() <= QUOTED_BYTES {
        return Cow::Borrowed(message);
    }
    let mut out = String::with_capacity(message.len().min(MESSAGE_BYTES + 16));
    let mut rest = message;
    while let Some(open) = rest.find(['`', '"']) {
        let quote = &rest[open..open + 1];
        push_cutting_numbers(&mut out, &rest[..open]);
        out.push_str(quote);
        rest = &rest[open + 1..];
        let close = rest.find(quote).unwrap_or(rest.len());
        out.push_str(&prefix(&rest[..close], QUOTED_BYTES));
        rest = &rest[close..];
        if let Some(stripped) = rest.strip_prefix(quote) {
            out.push_str(quote);
            rest = stripped;
        }
    }
    push_cutting_numbers(&mut out, rest);
    match out.len() <= MESSAGE_BYTES {
        true => Cow::Owned(out),
        false => Cow::Owned(format!("{}… ({} bytes)", cut(&out, MESSAGE_BYTES), message.len())),
    }
}

/// Appends `text` with each run of ASCII digits longer than [`QUOTED_BYTES`] cut.
fn push_cutting_numbers(out: &mut String, text: &str) {
    let mut rest = text;
    while let Some(start) = rest.find(|c: char| c.is_ascii_digit()) {
        out.push_str(&rest[..start]);
        rest = &rest[start..];
        let end = rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len());
        out.push_str(&prefix(&rest[..end], QUOTED_BYTES));
        rest = &rest[end..];
    }
    out.push_str(rest);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_text_is_kept_whole() {
        assert_eq!(prefix("abc", 3), "abc");
        assert_eq!(bound_quotes("unknown variant `x`, expected `a`"), "unknown variant `x`, expected `a`");
    }

    #[test]
    fn long_quotations_keep_a_bounded_prefix() {
        let value = "v".repeat(1 << 20);
        let message = format!("unknown variant `{value}`, expected one of `orca`, `dsoa`");
        let bounded = bound_quotes(&message);
        assert!(bounded.len() < 200, "{bounded}");
        assert!(bounded.starts_with(&format!("unknown variant `{}… (1048576 bytes)`", "v".repeat(QUOTED_BYTES))));
        assert!(bounded.ends_with(", expected one of `orca`, `dsoa`"), "{bounded}");
        let unterminated = format!("invalid value: string \"{value}");
        assert!(bound_quotes(&unterminated).len() < 200);
        let plain = "x ".repeat(1 << 16);
        assert!(bound_quotes(&plain).len() <= MESSAGE_BYTES + 32);
    }

    /// A long number outside quotes is cut like a quotation, and the whole message's cut
    /// names the length of the message it cut, not of what was left after the inner cuts.
    #[test]
    fn numbers_are_cut_and_cuts_name_what_they_cut() {
        let digits = "9".repeat(10_000);
        let message = format!("seeds[0]: {digits} is above 2^53");
        let bounded = bound_quotes(&message);
        assert_eq!(bounded, format!("seeds[0]: {}… (10000 bytes) is above 2^53", "9".repeat(QUOTED_BYTES)));
        let long = format!("`{}` and then {}", "q".repeat(100), "word ".repeat(1000));
        let bounded = bound_quotes(&long);
        assert!(bounded.ends_with(&format!("… ({} bytes)", long.len())), "{}", &bounded[bounded.len() - 30..]);
    }

    #[test]
    fn cuts_fall_on_character_boundaries() {
        assert_eq!(prefix("ééé", 3), "é… (6 bytes)");
    }
}
