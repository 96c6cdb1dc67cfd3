//! One demonstration: joint names, strictly increasing times (s) and joint angles (rad), validated.
//! CSV: header `t,<joint names>`, one sample a line, no blank lines except at the end; CRLF line
//! endings, a UTF-8 byte order mark and spaces around fields are accepted.

use std::fmt;
use std::path::Path;

use sha2::{Digest, Sha256};

use crate::quote::excerpt;

/// The fewest samples a demonstration may have.
pub const MIN_SAMPLES: usize = 5;

/// Where in a demonstration a problem is.
#[derive(Debug, Clone, PartialEq)]
pub enum Location {
    /// The demonstration as a whole.
    Whole,
    /// A line of the CSV text (1-based; the header is line 1).
    Line(usize),
    /// A sample (0-based), for demonstrations built in memory.
    Sample(usize),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Whole => Ok(()),
            Location::Line(n) => write!(f, "line {n}: "),
            Location::Sample(n) => write!(f, "sample {n}: "),
        }
    }
}

/// The rule a demonstration breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DemoRule {
    /// The file could not be read.
    #[error("cannot read: {0}")]
    Io(String),
    /// The text has no header line.
    #[error("empty file: expected a header `t,<joint names>`")]
    Empty,
    /// The header's first column is not `t`.
    #[error("header must start with `t`, found `{0}`")]
    HeaderTime(String),
    /// The header names no joint.
    #[error("header names no joint (expected `t,<joint names>`)")]
    NoJoints,
    /// A joint name is empty.
    #[error("joint name {0} is empty")]
    EmptyJointName(usize),
    /// A joint name appears twice.
    #[error("joint `{0}` appears twice")]
    DuplicateJoint(String),
    /// A line has the wrong number of fields.
    #[error("expected {expected} fields (t and {joints} joints), found {found}", joints = expected - 1)]
    FieldCount {
        /// 1 + number of joints.
        expected: usize,
        /// Fields on the line.
        found: usize,
    },
    /// A field is not a number.
    #[error("column `{column}`: `{text}` is not a number")]
    NotANumber {
        /// The column's name.
        column: String,
        /// The field.
        text: String,
    },
    /// A value is NaN or infinite.
    #[error("column `{column}`: value {value} is not finite")]
    NotFinite {
        /// The column's name.
        column: String,
        /// The value.
        value: f64,
    },
    /// Time does not strictly increase.
    #[error("time must strictly increase: {time} after {previous}")]
    TimeNotIncreasing {
        /// The previous sample's time.
        previous: f64,
        /// This sample's time.
        time: f64,
    },
    /// A blank line before the end of the data.
    #[error("blank line inside the data")]
    BlankLine,
    /// Too few samples.
    #[error("{found} samples: a demonstration needs at least {min}")]
    TooShort {
        /// Samples found.
        found: usize,
        /// [`MIN_SAMPLES`].
        min: usize,
    },
    /// Columns of different lengths (in-memory construction).
    #[error("joint `{joint}` has {found} samples, time has {expected}")]
    ColumnLength {
        /// The joint.
        joint: String,
        /// Samples of time.
        expected: usize,
        /// Samples of the joint.
        found: usize,
    },
}

/// A demonstration that breaks a rule: names the source (file), where, and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {location}{rule}")]
pub struct DemoError {
    /// The file (or other source) of the demonstration.
    pub file: String,
    /// Where in it.
    pub location: Location,
    /// The rule broken.
    pub rule: DemoRule,
}

/// A validated demonstration. Angles are stored per joint: `q(i)[l]` is joint `i` at sample `l`.
#[derive(Debug, Clone, PartialEq)]
pub struct Demo {
    source: String,
    joints: Vec<String>,
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    from_text: bool,
}

impl Demo {
    /// Builds a demonstration from columns, with the same validation as the CSV reader.
    /// `q[i]` holds joint `i`'s samples.
    pub fn new(
        source: impl Into<String>,
        joints: Vec<String>,
        t: Vec<f64>,
        q: Vec<Vec<f64>>,
    ) -> Result<Demo, DemoError> {
        let source = source.into();
        let err = |location, rule| DemoError {
            file: source.clone(),
            location,
            rule,
        };
        check_joints(&joints).map_err(|rule| err(Location::Whole, rule))?;
        if q.len() != joints.len() {
            return Err(err(
                Location::Whole,
                DemoRule::FieldCount {
                    expected: joints.len() + 1,
                    found: q.len() + 1,
                },
            ));
        }
        for (name, column) in joints.iter().zip(&q) {
            if column.len() != t.len() {
                return Err(err(
                    Location::Whole,
                    DemoRule::ColumnLength {
                        joint: name.clone(),
                        expected: t.len(),
                        found: column.len(),
                    },
                ));
            }
        }
        for l in 0..t.len() {
            check_finite("t", t[l]).map_err(|rule| err(Location::Sample(l), rule))?;
            for (name, column) in joints.iter().zip(&q) {
                check_finite(name, column[l]).map_err(|rule| err(Location::Sample(l), rule))?;
            }
            if l > 0 && t[l] <= t[l - 1] {
                return Err(err(
                    Location::Sample(l),
                    DemoRule::TimeNotIncreasing {
                        previous: t[l - 1],
                        time: t[l],
                    },
                ));
            }
        }
        check_length(t.len()).map_err(|rule| err(Location::Whole, rule))?;
        Ok(Demo {
            source,
            joints,
            t,
            q,
            from_text: false,
        })
    }

    /// Parses CSV text; `source` names it in errors (usually the file's path).
    pub fn parse_csv(text: &str, source: &str) -> Result<Demo, DemoError> {
        let err = |line, rule| DemoError {
            file: source.to_string(),
            location: Location::Line(line),
            rule,
        };
        // A UTF-8 byte order mark (spreadsheet exports write one) is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let Some((_, header)) = lines.next() else {
            return Err(DemoError {
                file: source.to_string(),
                location: Location::Whole,
                rule: DemoRule::Empty,
            });
        };
        let mut fields = header.split(',').map(str::trim);
        let first = fields.next().unwrap_or("");
        if first != "t" {
            return Err(err(1, DemoRule::HeaderTime(excerpt(first))));
        }
        let joints: Vec<String> = fields.map(str::to_string).collect();
        check_joints(&joints).map_err(|rule| err(1, rule))?;
        let n = joints.len();
        let mut t = Vec::new();
        let mut q = vec![Vec::new(); n];
        let mut blank_at = None;
        for (number, line) in lines {
            if line.trim().is_empty() {
                blank_at.get_or_insert(number);
                continue;
            }
            if let Some(blank) = blank_at {
                return Err(err(blank, DemoRule::BlankLine));
            }
            let mut count = 0;
            for (column, field) in line.split(',').enumerate() {
                count += 1;
                if column > n {
                    continue;
                }
                let name = if column == 0 {
                    "t"
                } else {
                    &joints[column - 1]
                };
                let text = field.trim();
                let value: f64 = text.parse().map_err(|_| {
                    err(
                        number,
                        DemoRule::NotANumber {
                            column: name.to_string(),
                            text: excerpt(text),
                        },
                    )
                })?;
                check_finite(name, value).map_err(|rule| err(number, rule))?;
                if column == 0 {
                    if let Some(&previous) = t.last()
                        && value <= previous
                    {
                        return Err(err(
                            number,
                            DemoRule::TimeNotIncreasing {
                                previous,
                                time: value,
                            },
                        ));
                    }
                    t.push(value);
                } else {
                    q[column - 1].push(value);
                }
            }
            if count != n + 1 {
                return Err(err(
                    number,
                    DemoRule::FieldCount {
                        expected: n + 1,
                        found: count,
                    },
                ));
            }
        }
        check_length(t.len()).map_err(|rule| DemoError {
            file: source.to_string(),
            location: Location::Whole,
            rule,
        })?;
        Ok(Demo {
            source: source.to_string(),
            joints,
            t,
            q,
            from_text: true,
        })
    }

    /// Reads and parses a CSV file; errors name the path.
    pub fn read_csv(path: &Path) -> Result<Demo, DemoError> {
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DemoError {
            file: source.clone(),
            location: Location::Whole,
            rule: DemoRule::Io(e.to_string()),
        })?;
        Demo::parse_csv(&text, &source)
    }

    /// The CSV text (shortest round-trip formatting: parsing it gives back the same numbers).
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.t.len() * 20 * (self.joints.len() + 1));
        self.write_csv(|chunk| out.push_str(chunk));
        out
    }

    /// Writes the text of [`Demo::to_csv`] to `out`, a line at a time (no copy of the whole
    /// text in memory).
    pub fn write_csv_to(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        let mut result = Ok(());
        self.write_csv(|chunk| {
            if result.is_ok() {
                result = out.write_all(chunk.as_bytes());
            }
        });
        result
    }

    /// SHA-256 (lowercase hex) of [`Demo::to_csv`]: the same data gives the same hash however the
    /// file was formatted. Streams the text into the hash, line by line.
    pub fn sha256(&self) -> String {
        let mut hasher = Sha256::new();
        self.write_csv(|chunk| hasher.update(chunk.as_bytes()));
        hasher
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// Hands the CSV text to `sink` a line at a time.
    fn write_csv(&self, mut sink: impl FnMut(&str)) {
        let mut line = String::with_capacity(24 * (self.joints.len() + 1));
        line.push('t');
        for name in &self.joints {
            line.push(',');
            line.push_str(name);
        }
        line.push('\n');
        sink(&line);
        for l in 0..self.t.len() {
            line.clear();
            crate::decimal::push_f64(&mut line, self.t[l]);
            for column in &self.q {
                line.push(',');
                crate::decimal::push_f64(&mut line, column[l]);
            }
            line.push('\n');
            sink(&line);
        }
    }

    /// Where the demonstration came from (a path, or a name given to [`Demo::new`]).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Joint names, in column order.
    pub fn joints(&self) -> &[String] {
        &self.joints
    }

    /// Sample times (s), strictly increasing.
    pub fn t(&self) -> &[f64] {
        &self.t
    }

    /// Angles of joint `i` (rad), one per sample.
    pub fn q(&self, i: usize) -> &[f64] {
        &self.q[i]
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Always false: a demonstration has at least [`MIN_SAMPLES`] samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The location of sample `l` for error messages: its CSV line when read from text.
    pub fn location(&self, l: usize) -> Location {
        if self.from_text {
            Location::Line(l + 2)
        } else {
            Location::Sample(l)
        }
    }
}

fn check_joints(joints: &[String]) -> Result<(), DemoRule> {
    if joints.is_empty() {
        return Err(DemoRule::NoJoints);
    }
    for (i, name) in joints.iter().enumerate() {
        if name.trim().is_empty() {
            return Err(DemoRule::EmptyJointName(i + 1));
        }
        if joints[..i].contains(name) {
            return Err(DemoRule::DuplicateJoint(excerpt(name)));
        }
    }
    Ok(())
}

fn check_finite(column: &str, value: f64) -> Result<(), DemoRule> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(DemoRule::NotFinite {
            column: column.to_string(),
            value,
        })
    }
}

fn check_length(found: usize) -> Result<(), DemoRule> {
    if found < MIN_SAMPLES {
        Err(DemoRule::TooShort {
            found,
            min: MIN_SAMPLES,
        })
    } else {
        Ok(())
    }
}
