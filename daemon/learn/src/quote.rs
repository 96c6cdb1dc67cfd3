//! How much of a bad input an error message quotes: a short excerpt, never the whole line (a
//! corrupt file may hold a line of gigabytes). The one cap of every quote in a message.

/// The most bytes of input an error message quotes.
pub const MAX_QUOTE_BYTES: usize = 64;

/// The most bytes of a line of a parser's own explanation (the rule, which may itself quote a
/// value): long enough for every rule of ours, short enough that no input can swell a log.
pub const MAX_EXPLANATION_BYTES: usize = 512;

/// `text` when it is short; otherwise its first [`MAX_QUOTE_BYTES`] (cut at a character
/// boundary), `...` and its length in bytes.
pub fn excerpt(text: &str) -> String {
    cut(text, MAX_QUOTE_BYTES)
}

fn cut(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} bytes)", &text[..end], text.len())
}

/// A multi-line message of a parser: the lines that quote the input (`20 | text`, under a
/// gutter of line numbers) cut to an [`excerpt`], its explanation to [`MAX_EXPLANATION_BYTES`].
pub fn excerpt_lines(message: &str) -> String {
    message
        .lines()
        .map(|line| {
            let quoted = line
                .split_once(" | ")
                .is_some_and(|(gutter, _)| gutter.trim().chars().all(|c| c.is_ascii_digit()));
            cut(
                line,
                if quoted {
                    MAX_QUOTE_BYTES
                } else {
                    MAX_EXPLANATION_BYTES
                },
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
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
        let rule = format!("joint[15]: {}", "a rule of ours ".repeat(8));
        let message = format!(
            "line 1\n   |\n20 | {}\n   | ^\n{rule}\n{}",
            "z".repeat(1000),
            "y".repeat(10_000)
        );
        let lines: Vec<String> = excerpt_lines(&message).lines().map(str::to_owned).collect();
        assert_eq!(lines.len(), 6);
        assert_eq!(lines[2], excerpt(&format!("20 | {}", "z".repeat(1000))));
        assert_eq!(lines[4], rule, "the explanation is kept whole");
        assert!(lines[5].len() <= MAX_EXPLANATION_BYTES + 20, "{}", lines[5]);
    }
}
