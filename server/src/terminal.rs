//! Stored text made safe for a terminal: control characters (ESC, BEL, CR, ...) that a
//! worker's error or an old config may hold are printed escaped, never sent raw.

use std::borrow::Cow;

/// `text` with every control character written as `\u{..}`; unchanged (and not
/// copied) when it has none.
pub fn printable(text: &str) -> Cow<'_, str> {
    match text.chars().any(char::is_control) {
        false => Cow::Borrowed(text),
        true => Cow::Owned(
            text.chars()
                .map(|ch| match ch.is_control() {
                    true => ch.escape_unicode().to_string(),
                    false => ch.to_string(),
                })
                .collect(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_and_other_text_kept() {
        assert_eq!(printable("run failed: \u{1b}[31mred\u{7}\r\n"), "run failed: \\u{1b}[31mred\\u{7}\\u{d}\\u{a}");
        assert!(matches!(printable("plain text, ünïcode"), Cow::Borrowed("plain text, ünïcode")));
    }
}
