//! The skill file: everything training learned, as TOML (format version, joints, codebooks, HMMs,
//! auxiliary outputs per state, knots, duration, the demonstrations' hashes).

use serde::{Deserialize, Serialize};

use super::auxiliary::StateOutput;
use super::caps::{MAX_HMM_ENTRIES, MAX_STATES, MAX_SYMBOLS};
use super::codebook::Codebook;
use super::hmm::Hmm;
use super::interp::Interpolation;
use super::phase::PhaseTable;
use super::quote::{excerpt, excerpt_lines};
use super::stats::median;

/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// A trained skill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Skill {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Joint names in the demonstrations' order.
    pub joints: Vec<String>,
    /// Default duration of the generated motion (s): the mean trimmed demonstration duration.
    pub duration: f64,
    /// Interpolation between the knots.
    pub interpolation: Interpolation,
    /// The demonstrations it was trained on.
    pub demos: Vec<DemoRecord>,
    /// One model per joint, in [`Skill::joints`] order (at most [`MAX_HMM_ENTRIES`] in all).
    #[serde(deserialize_with = "bounded_joints")]
    pub joint: Vec<JointModel>,
    /// The demonstrations' spread along the phase, for following the wearer; absent in skills
    /// trained before it existed (they play at fixed pace only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<PhaseTable>,
}

/// Reads the `[[joint]]` tables, refusing the one that takes the skill past [`MAX_HMM_ENTRIES`]
/// before the next is built.
fn bounded_joints<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> Result<Vec<JointModel>, D::Error> {
    struct Joints;
    impl<'de> serde::de::Visitor<'de> for Joints {
        type Value = Vec<JointModel>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an array of [[joint]] tables")
        }

        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> Result<Self::Value, A::Error> {
            let mut joints = Vec::new();
            let mut entries = 0usize;
            while let Some(joint) = seq.next_element::<JointModel>()? {
                entries += joint.hmm.matrix_entries();
                if entries > MAX_HMM_ENTRIES {
                    return Err(serde::de::Error::custom(format!(
                        "joint[{}] (`{}`): the HMMs up to it hold {entries} matrix entries, more than the {MAX_HMM_ENTRIES} a skill may have",
                        joints.len(),
                        joint.name
                    )));
                }
                joints.push(joint);
            }
            Ok(joints)
        }
    }
    deserializer.deserialize_seq(Joints)
}

/// A demonstration the skill was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoRecord {
    /// Its source (path) when trained.
    pub source: String,
    /// SHA-256 of its canonical CSV text (`Demo::sha256`).
    pub sha256: String,
    /// Samples in the file.
    pub samples: usize,
    /// First and last kept sample after trimming (inclusive).
    pub trimmed: [usize; 2],
    /// Trimmed duration (s).
    pub duration: f64,
}

impl DemoRecord {
    /// Kept samples per second: the intervals between its first and last kept sample over the
    /// time between them, to 9 significant digits (not finite when that time is zero).
    pub fn sample_rate(&self) -> f64 {
        significant(self.trimmed[1].saturating_sub(self.trimmed[0]) as f64 / self.duration)
    }
}

/// `x` rounded to 9 significant digits: a rate from sample counts and float durations, without
/// the last bits of rounding noise.
fn significant(x: f64) -> f64 {
    format!("{x:.8e}").parse().unwrap_or(x)
}

/// Everything learned for one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointModel {
    /// Joint name.
    pub name: String,
    /// Lower position limit (rad), when a robot was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    /// Upper position limit (rad), when a robot was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
    /// Codebook (increasing codewords, rad).
    pub codebook: Codebook,
    /// Mean squared quantisation error of the codebook (rad^2).
    pub distortion: f64,
    /// Regions (key-points) per demonstration.
    pub regions: Vec<usize>,
    /// The absolute hysteresis floor used (rad): `hysteresis_noise` times the estimated white noise.
    pub hysteresis_margin: f64,
    /// The trained HMM, checked on load; both matrices stored compactly and exactly (`a` as one
    /// band per row, `b` as a base value per row and its exceptions: docs/method.md, "The skill
    /// file"). Dense `a` and `b` are read too.
    #[serde(with = "compact")]
    pub hmm: Hmm,
    /// Auxiliary output per state.
    pub states: Vec<StateOutput>,
    /// Knots `[normalised time, angle]` of the generated trajectory, times strictly increasing
    /// from 0 to 1.
    pub knots: Vec<[f64; 2]>,
}

/// A skill file that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {message}")]
pub struct SkillError {
    /// The file (source) read.
    pub file: String,
    /// What is wrong (the field and the rule).
    pub message: String,
}

impl Skill {
    /// The TOML text (an error only if the skill cannot be represented, which training never
    /// produces).
    pub fn to_toml_string(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self).map(|text| shorten_floats(&text))
    }

    /// Parses and checks a skill file; `source` names it in errors. The version is checked first,
    /// so a file of another version is refused as such.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Skill, SkillError> {
        let err = |message: String| SkillError {
            file: source.to_string(),
            message,
        };
        let parse_error = |e: toml::de::Error| err(excerpt_lines(&e.to_string()));
        let table: toml::Table = toml::from_str(text).map_err(parse_error)?;
        match table.get("format_version") {
            None => return Err(err("missing field `format_version`".into())),
            Some(toml::Value::Integer(v)) if *v == i64::from(FORMAT_VERSION) => {}
            Some(other) => {
                return Err(err(format!(
                    "format_version = {}: unsupported (this build reads version {FORMAT_VERSION})",
                    excerpt(&other.to_string())
                )));
            }
        }
        let skill: Skill = toml::from_str(text).map_err(parse_error)?;
        skill.check().map_err(err)?;
        Ok(skill)
    }

    /// The demonstrations' sample rate (Hz): the median of their kept samples per second, to 9
    /// significant digits (50 Hz recordings give 50, not 49.99999999999999); `None` when the
    /// skill records no demonstration with a usable rate.
    pub fn sample_rate(&self) -> Option<f64> {
        let mut rates: Vec<f64> = self
            .demos
            .iter()
            .map(DemoRecord::sample_rate)
            .filter(|r| r.is_finite() && *r > 0.0)
            .collect();
        if rates.is_empty() {
            return None;
        }
        Some(significant(median(&mut rates)))
    }

    /// Consistency of everything the trajectory and the HMM rely on.
    fn check(&self) -> Result<(), String> {
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(format!(
                "duration = {}: must be finite and > 0",
                self.duration
            ));
        }
        if self.joints.is_empty() {
            return Err("joints: must name at least one joint".into());
        }
        for (k, d) in self.demos.iter().enumerate() {
            if !(d.duration.is_finite() && d.duration > 0.0) {
                return Err(format!(
                    "demos[{k}].duration = {}: must be finite and > 0",
                    d.duration
                ));
            }
            let [first, last] = d.trimmed;
            if !(first < last && last < d.samples) {
                return Err(format!(
                    "demos[{k}].trimmed = [{first}, {last}]: must be increasing and within its {} samples",
                    d.samples
                ));
            }
        }
        if self.joint.len() != self.joints.len() {
            return Err(format!(
                "{} [[joint]] tables for {} joints",
                self.joint.len(),
                self.joints.len()
            ));
        }
        for (name, model) in self.joints.iter().zip(&self.joint) {
            if &model.name != name {
                return Err(format!(
                    "joint.name = `{}` where joints lists `{name}`",
                    model.name
                ));
            }
            model.check().map_err(|e| format!("joint `{name}`: {e}"))?;
        }
        if let Some(phase) = &self.phase {
            phase.check(self.joints.len())?;
        }
        Ok(())
    }
}

impl JointModel {
    fn check(&self) -> Result<(), String> {
        if let (Some(lo), Some(hi)) = (self.lower, self.upper)
            && !(lo.is_finite() && hi.is_finite() && lo <= hi)
        {
            return Err(format!(
                "limits [{lo}, {hi}]: must be finite with lower <= upper"
            ));
        }
        if self.lower.is_some() != self.upper.is_some() {
            return Err("lower and upper limits must be given together".into());
        }
        let n = self.hmm.n_states();
        if self.states.len() != n {
            return Err(format!(
                "hmm has {n} states, states has {}: must agree",
                self.states.len()
            ));
        }
        if self.hmm.n_symbols() != self.codebook.len() {
            return Err(format!(
                "hmm has {} symbols, the codebook {} codewords: must agree",
                self.hmm.n_symbols(),
                self.codebook.len()
            ));
        }
        if self.knots.len() < 2 {
            return Err("knots: need at least the start and the end".into());
        }
        for (k, knot) in self.knots.iter().enumerate() {
            if !(knot[0].is_finite() && knot[1].is_finite()) {
                return Err(format!("knots[{k}]: must be finite"));
            }
            if k > 0 && knot[0] <= self.knots[k - 1][0] {
                return Err(format!("knots[{k}]: times must strictly increase"));
            }
        }
        if self.knots[0][0] != 0.0 || self.knots[self.knots.len() - 1][0] != 1.0 {
            return Err("knots: times must run from 0 to 1".into());
        }
        Ok(())
    }
}

/// Rewrites the floats the TOML writer spelled out in full (it writes `5.6e-300` as `0.` and 300
/// digits) in exponent form, where that is shorter and reads back to the same bits; strings are
/// left alone. Text with multi-line strings (never written for a skill) is returned unchanged.
fn shorten_floats(text: &str) -> String {
    if text.contains("\"\"\"") || text.contains("'''") {
        return text.to_string();
    }
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let (mut i, mut copied) = (0, 0);
    let mut quote: Option<u8> = None;
    while i < bytes.len() {
        let c = bytes[i];
        if let Some(q) = quote {
            if q == b'"' && c == b'\\' {
                i += 2;
                continue;
            }
            if c == q {
                quote = None;
            }
            i += 1;
            continue;
        }
        if c == b'"' || c == b'\'' {
            quote = Some(c);
            i += 1;
            continue;
        }
        let after_word = i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_');
        let starts_number =
            c.is_ascii_digit() || (c == b'-' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit));
        if !starts_number || after_word {
            i += 1;
            continue;
        }
        let start = i;
        i += 1;
        while i < bytes.len()
            && matches!(
                bytes[i],
                b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+' | b'_'
            )
        {
            i += 1;
        }
        let token = &text[start..i];
        if token.len() <= 20 || !token.contains('.') || token.contains(['e', 'E', '_']) {
            continue;
        }
        let Ok(value) = token.parse::<f64>() else {
            continue;
        };
        let short = format!("{value:e}");
        if short.len() < token.len()
            && short.parse::<f64>().map(f64::to_bits) == Ok(value.to_bits())
        {
            out.push_str(&text[copied..start]);
            out.push_str(&short);
            copied = i;
        }
    }
    out.push_str(&text[copied..]);
    out
}

/// The HMM with `a` stored as one band per row and `b` as a base value per row plus its other
/// entries (see [`JointModel::hmm`]).
mod compact {
    use serde::de::Error as _;
    use serde::ser::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use super::{Hmm, MAX_STATES, MAX_SYMBOLS};

    pub fn serialize<S: Serializer>(hmm: &Hmm, serializer: S) -> Result<S::Ok, S::Error> {
        let mut table = match toml::Value::try_from(hmm).map_err(S::Error::custom)? {
            toml::Value::Table(t) => t,
            _ => return Err(S::Error::custom("hmm: not a table")),
        };
        let Some(toml::Value::Array(rows)) = table.remove("a") else {
            return Err(S::Error::custom("hmm: no `a`"));
        };
        let (mut first, mut band) = (
            Vec::with_capacity(rows.len()),
            Vec::with_capacity(rows.len()),
        );
        for row in rows {
            let toml::Value::Array(row) = row else {
                return Err(S::Error::custom("hmm: `a` row is not an array"));
            };
            let nonzero = |v: &toml::Value| v.as_float().is_none_or(|x| x != 0.0);
            let start = row.iter().position(nonzero).unwrap_or(0);
            let end = row.iter().rposition(nonzero).map_or(start, |e| e + 1);
            first.push(toml::Value::Integer(start as i64));
            band.push(toml::Value::Array(row[start..end].to_vec()));
        }
        table.insert("a_first".into(), toml::Value::Array(first));
        table.insert("a_band".into(), toml::Value::Array(band));
        let Some(toml::Value::Array(rows)) = table.remove("b") else {
            return Err(S::Error::custom("hmm: no `b`"));
        };
        let mut width = 0;
        let (mut base, mut columns, mut values) = (Vec::new(), Vec::new(), Vec::new());
        for row in rows {
            let Some(row) = row.as_array().and_then(|r| {
                r.iter()
                    .map(toml::Value::as_float)
                    .collect::<Option<Vec<_>>>()
            }) else {
                return Err(S::Error::custom("hmm: `b` row is not an array of numbers"));
            };
            width = row.len();
            // The most common value, compared bit for bit (the smallest bits on a tie).
            let mut bits: Vec<u64> = row.iter().map(|v| v.to_bits()).collect();
            bits.sort_unstable();
            let common = bits
                .chunk_by(|x, y| x == y)
                .max_by_key(|run| (run.len(), std::cmp::Reverse(run[0])))
                .map_or(0, |run| run[0]);
            let (mut cols, mut vals) = (Vec::new(), Vec::new());
            for (v, x) in row.iter().enumerate() {
                if x.to_bits() != common {
                    cols.push(toml::Value::Integer(v as i64));
                    vals.push(toml::Value::Float(*x));
                }
            }
            base.push(toml::Value::Float(f64::from_bits(common)));
            columns.push(toml::Value::Array(cols));
            values.push(toml::Value::Array(vals));
        }
        table.insert("b_width".into(), toml::Value::Integer(width as i64));
        table.insert("b_base".into(), toml::Value::Array(base));
        table.insert("b_columns".into(), toml::Value::Array(columns));
        table.insert("b_values".into(), toml::Value::Array(values));
        table.serialize(serializer)
    }

    /// The HMM as stored: `a` dense or as its band, `b` dense or as base values and exceptions.
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Stored {
        pi: Vec<f64>,
        a: Option<Vec<Vec<f64>>>,
        a_first: Option<Vec<usize>>,
        a_band: Option<Vec<Vec<f64>>>,
        b: Option<Vec<Vec<f64>>>,
        b_width: Option<usize>,
        b_base: Option<Vec<f64>>,
        b_columns: Option<Vec<Vec<usize>>>,
        b_values: Option<Vec<Vec<f64>>>,
        end_state: Option<usize>,
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Hmm, D::Error> {
        let stored = Stored::deserialize(deserializer)?;
        let n = stored.pi.len();
        // Bounded before anything of size n x n or n x width is allocated: a damaged file must
        // be an error, not an allocation that aborts the daemon.
        if n > MAX_STATES {
            return Err(D::Error::custom(format!(
                "hmm.pi: {n} states, more than the {MAX_STATES} a skill may have"
            )));
        }
        let a = match (stored.a, stored.a_first, stored.a_band) {
            (Some(a), None, None) => a,
            (None, Some(first), Some(band)) => {
                banded_a(n, &first, band).map_err(D::Error::custom)?
            }
            _ => {
                return Err(D::Error::custom(
                    "hmm: expected `a`, or `a_first` and `a_band`",
                ));
            }
        };
        let b = match (
            stored.b,
            stored.b_width,
            stored.b_base,
            stored.b_columns,
            stored.b_values,
        ) {
            (Some(b), None, None, None, None) => b,
            (None, Some(width), Some(base), Some(columns), Some(values)) => {
                compact_b(width, &base, &columns, &values).map_err(D::Error::custom)?
            }
            _ => {
                return Err(D::Error::custom(
                    "hmm: expected `b`, or `b_width`, `b_base`, `b_columns` and `b_values`",
                ));
            }
        };
        Hmm::new(stored.pi, a, b)
            .and_then(|hmm| hmm.with_end_state(stored.end_state))
            .map_err(|e| D::Error::custom(e.to_string()))
    }

    /// The dense `a` of `n` states from its band rows.
    fn banded_a(n: usize, first: &[usize], band: Vec<Vec<f64>>) -> Result<Vec<Vec<f64>>, String> {
        if band.len() != n || first.len() != n {
            return Err(format!(
                "hmm.a_first and hmm.a_band: expected {n} rows (one per state), found {} and {}",
                first.len(),
                band.len()
            ));
        }
        let mut rows = Vec::with_capacity(n);
        for (i, (&start, entries)) in first.iter().zip(band).enumerate() {
            if start.saturating_add(entries.len()) > n {
                return Err(format!(
                    "hmm.a_band[{i}]: {} entries from column {start} go past the {n} states",
                    entries.len()
                ));
            }
            let mut row = vec![0.0; n];
            row[start..start + entries.len()].copy_from_slice(&entries);
            rows.push(row);
        }
        Ok(rows)
    }

    /// The dense `b` from each row's base value and its other entries.
    fn compact_b(
        width: usize,
        base: &[f64],
        columns: &[Vec<usize>],
        values: &[Vec<f64>],
    ) -> Result<Vec<Vec<f64>>, String> {
        if width > MAX_SYMBOLS {
            return Err(format!(
                "hmm.b_width: {width} symbols, more than the {MAX_SYMBOLS} a skill may have"
            ));
        }
        let n = base.len();
        if columns.len() != n || values.len() != n {
            return Err(format!(
                "hmm: b_base has {n} rows, b_columns {} and b_values {}",
                columns.len(),
                values.len()
            ));
        }
        let mut rows = Vec::with_capacity(n);
        for (i, ((&base, cols), vals)) in base.iter().zip(columns).zip(values).enumerate() {
            if cols.len() != vals.len() {
                return Err(format!(
                    "hmm.b_columns[{i}]: {} columns for {} values",
                    cols.len(),
                    vals.len()
                ));
            }
            let mut row = vec![base; width];
            let mut previous = None;
            for (&c, &v) in cols.iter().zip(vals) {
                if c >= width || previous.is_some_and(|p| c <= p) {
                    return Err(format!(
                        "hmm.b_columns[{i}]: columns must increase and lie below b_width = {width}"
                    ));
                }
                previous = Some(c);
                row[c] = v;
            }
            rows.push(row);
        }
        Ok(rows)
    }
}

#[cfg(test)]
mod tests {
    use super::shorten_floats;

    #[test]
    fn long_floats_get_exponents_exactly_and_strings_stay() {
        let tiny = 5.65290506787796e-301_f64;
        let huge = 1.25e300_f64;
        let text = toml::to_string(&toml::toml! {
            source = "0.000000000000000000000000000000001 stays"
            values = [0.15012256581948516, 0.25]
        })
        .expect("toml");
        // As the TOML writer spells them: in full, an integral value with ".0".
        let values = format!("x = [{tiny}, {huge}.0, -{tiny}]\n");
        assert!(
            values.len() > 600,
            "the writer's spelling: {} bytes",
            values.len()
        );
        let short = shorten_floats(&format!("{text}{values}"));
        assert!(
            short.contains("\"0.000000000000000000000000000000001 stays\""),
            "{short}"
        );
        assert!(short.contains("0.15012256581948516"), "{short}");
        assert!(
            short.ends_with("x = [5.65290506787796e-301, 1.25e300, -5.65290506787796e-301]\n"),
            "{short}"
        );
        let back: toml::Table = toml::from_str(&short).expect("still TOML");
        let x: Vec<u64> = back["x"]
            .as_array()
            .expect("x")
            .iter()
            .map(|v| v.as_float().expect("float").to_bits())
            .collect();
        assert_eq!(x, [tiny.to_bits(), huge.to_bits(), (-tiny).to_bits()]);
    }
}
