//! How much of a bad input an error message quotes: a short excerpt, never the whole line (a
//! corrupt file may hold a line of gigabytes). The one cap of every quote in a message.

/// The most bytes of input an error message quotes.
pub const MAX_QUOTE_BYTES: usize = 64;

/// `text` when it is short; otherwise its first [`MAX_QUOTE_BYTES`] (cut at a character
/// boundary), `...` and its length in bytes.
pub fn excerpt(text: &str) -> String {
    if text.len() <= MAX_QUOTE_BYTES {
        return text.to_owned();
    }
    let mut end = MAX_QUOTE_BYTES;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} bytes)", &text[..end], text.len())
}

/// A multi-line message (a parser's, which quotes the bad line) with each line cut to an
/// [`excerpt`].
pub fn excerpt_lines(message: &str) -> String {
    message.lines().map(excerpt).collect::<Vec<_>>().join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_text_is_quoted_whole_and_long_text_is_cut_at_a_character() {
        assert_eq!(excerpt("t,a,b"), "t,a,b");
        let exact = "x".repeat(MAX_QUOTE_BYTES);
        assert_eq!(excerpt(&exact), exact);
        let long = "é".repeat(MAX_QUOTE_BYTES);
        let cut = excerpt(&long);
        // 64 bytes of two-byte characters: 32 whole ones.
        assert_eq!(cut, format!("{}... (128 bytes)", "é".repeat(32)));
        let odd = format!("a{}", "é".repeat(40));
        assert!(excerpt(&odd).starts_with(&format!("a{}...", "é".repeat(31))));
        let message = format!("line 1\n{}\n  ^", "z".repeat(1000));
        let lines: Vec<String> = excerpt_lines(&message).lines().map(str::to_owned).collect();
        assert_eq!(lines.len(), 3);
        assert!(
            lines.iter().all(|l| l.len() <= MAX_QUOTE_BYTES + 20),
            "{lines:?}"
        );
    }
}
