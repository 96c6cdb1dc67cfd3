//! Fixed-capacity text fields: UTF-8 in a `[u8; N]`, terminated by NUL, zero-filled after it.
//!
//! Names (skills, joints) are canonical: exactly one encoding per name, so that two names compare
//! equal byte by byte. Readers check the terminator, the UTF-8 and, for names, the zero tail and
//! the naming rule. Writers of free text (reasons) truncate at a character boundary.

use crate::validate::ValidationError;

/// Reads the text of a NUL-terminated field: the bytes before the first NUL, as UTF-8.
pub fn read_text<'a>(
    bytes: &'a [u8],
    field: &'static str,
    index: usize,
) -> Result<&'a str, ValidationError> {
    let end = bytes
        .iter()
        .position(|&b| b == 0)
        .ok_or(ValidationError::NotTerminated {
            field,
            index,
            cap: bytes.len(),
        })?;
    core::str::from_utf8(&bytes[..end]).map_err(|_| ValidationError::InvalidUtf8 { field, index })
}

/// Reads a canonical name: non-empty text with only zero bytes after its terminator.
fn read_name<'a>(
    bytes: &'a [u8],
    field: &'static str,
    index: usize,
) -> Result<&'a str, ValidationError> {
    let name = read_text(bytes, field, index)?;
    if name.is_empty() {
        return Err(ValidationError::BadName {
            field,
            index,
            rule: "name is empty",
        });
    }
    if bytes[name.len()..].iter().any(|&b| b != 0) {
        return Err(ValidationError::BadName {
            field,
            index,
            rule: "bytes after the NUL terminator must be zero",
        });
    }
    Ok(name)
}

/// Reads a skill name and checks its rule ([`check_skill_name`]).
pub fn read_skill_name<'a>(
    bytes: &'a [u8],
    field: &'static str,
) -> Result<&'a str, ValidationError> {
    let name = read_name(bytes, field, 0)?;
    check_skill_name(name, bytes.len(), field)?;
    Ok(name)
}

/// Reads the joint name number `index` of an array of names and checks its rule
/// ([`check_joint_name`]).
pub fn read_joint_name<'a>(
    bytes: &'a [u8],
    field: &'static str,
    index: usize,
) -> Result<&'a str, ValidationError> {
    let name = read_name(bytes, field, index)?;
    check_joint_name(name, bytes.len(), field, index)?;
    Ok(name)
}

/// The skill naming rule, the one of the wire, the daemon's storage, the command line and the
/// Python client: 1 to `cap - 1` bytes of `[A-Za-z0-9_-]`, the first a letter or a digit (a skill
/// name is also a file and folder name of the daemon's storage, and never looks like an option).
pub fn check_skill_name(
    name: &str,
    cap: usize,
    field: &'static str,
) -> Result<(), ValidationError> {
    let bad = |rule| ValidationError::BadName {
        field,
        index: 0,
        rule,
    };
    if name.is_empty() {
        return Err(bad("name is empty"));
    }
    if name.len() >= cap {
        return Err(bad(
            "name is longer than the field's capacity minus its NUL terminator",
        ));
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(bad("skill names use only A-Z a-z 0-9 _ -"));
    }
    if !name.as_bytes()[0].is_ascii_alphanumeric() {
        return Err(bad("skill names start with a letter or a digit"));
    }
    Ok(())
}

/// The joint naming rule: 1 to `cap - 1` bytes of UTF-8 without control characters, whitespace,
/// commas or double quotes (joint names are CSV column headers).
pub fn check_joint_name(
    name: &str,
    cap: usize,
    field: &'static str,
    index: usize,
) -> Result<(), ValidationError> {
    let bad = |rule| ValidationError::BadName { field, index, rule };
    if name.is_empty() {
        return Err(bad("name is empty"));
    }
    if name.len() >= cap {
        return Err(bad(
            "name is longer than the field's capacity minus its NUL terminator",
        ));
    }
    if name
        .chars()
        .any(|c| c.is_control() || c.is_whitespace() || c == ',' || c == '"')
    {
        return Err(bad(
            "joint names contain no control characters, whitespace, commas or quotes",
        ));
    }
    Ok(())
}

/// Writes `text` exactly into a field (zero-filled after it). Fails if it does not fit with its
/// terminator or contains a NUL.
pub fn write_text<const N: usize>(
    text: &str,
    field: &'static str,
) -> Result<[u8; N], ValidationError> {
    if text.len() >= N {
        return Err(ValidationError::BadName {
            field,
            index: 0,
            rule: "text is longer than the field's capacity minus its NUL terminator",
        });
    }
    if text.bytes().any(|b| b == 0) {
        return Err(ValidationError::BadName {
            field,
            index: 0,
            rule: "text contains a NUL byte",
        });
    }
    let mut out = [0u8; N];
    out[..text.len()].copy_from_slice(text.as_bytes());
    Ok(out)
}

/// Writes as much of `text` as fits (cut at a character boundary; a NUL ends it early).
pub fn write_text_truncated<const N: usize>(text: &str) -> [u8; N] {
    let text = text.split('\0').next().unwrap_or("");
    let mut end = text.len().min(N.saturating_sub(1));
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let mut out = [0u8; N];
    out[..end].copy_from_slice(&text.as_bytes()[..end]);
    out
}

/// Encodes a skill name after checking its rule.
pub fn skill_name<const N: usize>(
    name: &str,
    field: &'static str,
) -> Result<[u8; N], ValidationError> {
    check_skill_name(name, N, field)?;
    write_text(name, field)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SKILL_NAME_CAP;

    #[test]
    fn text_round_trips_and_reports_missing_terminator_and_bad_utf8() {
        let field: [u8; 8] = write_text("héllo", "reason").unwrap();
        assert_eq!(read_text(&field, "reason", 0), Ok("héllo"));
        assert_eq!(
            read_text(&[b'a'; 8], "reason", 0),
            Err(ValidationError::NotTerminated {
                field: "reason",
                index: 0,
                cap: 8
            })
        );
        assert_eq!(
            read_text(&[0xff, 0xfe, 0, 0], "reason", 0),
            Err(ValidationError::InvalidUtf8 {
                field: "reason",
                index: 0
            })
        );
        assert!(
            write_text::<5>("hello", "reason").is_err(),
            "5 bytes need a 6-byte field"
        );
        assert!(write_text::<8>("a\0b", "reason").is_err());
    }

    #[test]
    fn truncation_keeps_whole_characters_and_a_terminator() {
        // "ééé" is 6 bytes; a 6-byte field holds 5 bytes of text: two whole "é".
        let field: [u8; 6] = write_text_truncated("ééé");
        assert_eq!(read_text(&field, "reason", 0), Ok("éé"));
        let field: [u8; 4] = write_text_truncated("ab\0cd");
        assert_eq!(read_text(&field, "reason", 0), Ok("ab"));
        let field: [u8; 1] = write_text_truncated("abc");
        assert_eq!(read_text(&field, "reason", 0), Ok(""));
    }

    #[test]
    fn skill_names_follow_the_rule() {
        for good in ["reach", "A-b_9", &"x".repeat(SKILL_NAME_CAP - 1)] {
            let bytes: [u8; SKILL_NAME_CAP] = skill_name(good, "skill").unwrap();
            assert_eq!(read_skill_name(&bytes, "skill"), Ok(good));
        }
        for bad in [
            "",
            "a b",
            "a/b",
            "..",
            "é",
            "-x",
            "_x",
            &"x".repeat(SKILL_NAME_CAP),
        ] {
            assert!(
                skill_name::<SKILL_NAME_CAP>(bad, "skill").is_err(),
                "{bad:?}"
            );
        }
        // Garbage after the terminator makes the encoding non-canonical.
        let mut bytes: [u8; SKILL_NAME_CAP] = skill_name("reach", "skill").unwrap();
        bytes[10] = b'x';
        assert!(matches!(
            read_skill_name(&bytes, "skill"),
            Err(ValidationError::BadName { field: "skill", .. })
        ));
        assert!(read_skill_name(&[0u8; SKILL_NAME_CAP], "skill").is_err());
    }

    #[test]
    fn joint_names_allow_urdf_names_but_not_csv_breakers() {
        assert!(check_joint_name("shoulder_flexion", 32, "joint_names", 0).is_ok());
        assert!(check_joint_name("elbow.pitch", 32, "joint_names", 0).is_ok());
        for bad in ["", "a,b", "a b", "a\"b", "a\nb"] {
            assert!(
                check_joint_name(bad, 32, "joint_names", 2).is_err(),
                "{bad:?}"
            );
        }
    }
}
