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

/// `message` with every quotation (between backticks or double quotes) cut to
/// [`QUOTED_BYTES`], and the whole cut to [`MESSAGE_BYTES`].
pub fn bound_quotes(message: &str) -> Cow<'_, str> {
    if message.len() <= QUOTED_BYTES {
        return Cow::Borrowed(message);
    }
    let mut out = String::with_capacity(message.len().min(MESSAGE_BYTES + 16));
    let mut rest = message;
    while let Some(open) = rest.find(['`', '"']) {
        let quote = &rest[open..open + 1];
        out.push_str(&rest[..=open]);
        rest = &rest[open + 1..];
        let close = rest.find(quote).unwrap_or(rest.len());
        out.push_str(&prefix(&rest[..close], QUOTED_BYTES));
        rest = &rest[close..];
        if let Some(stripped) = rest.strip_prefix(quote) {
            out.push_str(quote);
            rest = stripped;
        }
    }
    out.push_str(rest);
    match out.len() <= MESSAGE_BYTES {
        true => Cow::Owned(out),
        false => Cow::Owned(prefix(&out, MESSAGE_BYTES).into_owned()),
    }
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

    #[test]
    fn cuts_fall_on_character_boundaries() {
        assert_eq!(prefix("ééé", 3), "é… (6 bytes)");
    }
}
