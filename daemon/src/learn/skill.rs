//! The skill file: everything training learned, as TOML (format version, joints, codebooks, HMMs,
//! auxiliary outputs per state, knots, duration, the demonstrations' hashes).

use serde::{Deserialize, Serialize};

use super::codebook::Codebook;
use super::config::Interpolation;
use super::hmm::Hmm;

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
    /// One model per joint, in [`Skill::joints`] order.
    pub joint: Vec<JointModel>,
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

/// The auxiliary output of one HMM state (posterior-weighted over all key-points).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateOutput {
    /// Weighted mean angle mu_j (rad).
    pub mu: f64,
    /// Weighted mean normalised time tau_j.
    pub tau: f64,
    /// Weighted mean normalised dwell d_j.
    pub dwell: f64,
    /// Weighted variance of the key-point angles s_j^2 (rad^2).
    pub variance: f64,
    /// Expected visits per demonstration (sum of posteriors / number of demonstrations).
    pub occupancy: f64,
    /// Codeword of the state's most likely symbol (rad).
    pub codeword: f64,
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
    /// The trained HMM (`learn::hmm`'s serialised form, checked on load: `a[i][j] = P(j next | i)`,
    /// `b[i][v] = P(symbol v | state i)`, `end_state`), except that `a` is written as its band:
    /// `a_first[i]` is the column of row i's first stored entry and `a_band[i]` the entries from
    /// there to its last non-zero one (a left-right model's rows have band + 1 of N entries).
    /// A dense `a` is read too. Exact: the zeros left out are exact zeros.
    #[serde(with = "band")]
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
        toml::to_string(self)
    }

    /// Parses and checks a skill file; `source` names it in errors. The version is checked first,
    /// so a file of another version is refused as such.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Skill, SkillError> {
        let err = |message: String| SkillError {
            file: source.to_string(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        match table.get("format_version") {
            None => return Err(err("missing field `format_version`".into())),
            Some(toml::Value::Integer(v)) if *v == i64::from(FORMAT_VERSION) => {}
            Some(other) => {
                return Err(err(format!(
                    "format_version = {other}: unsupported (this build reads version {FORMAT_VERSION})"
                )));
            }
        }
        let skill: Skill = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        skill.check().map_err(err)?;
        Ok(skill)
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

/// The HMM with `a` stored as one band per row (see [`JointModel::hmm`]).
mod band {
    use serde::de::Error as _;
    use serde::ser::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use super::Hmm;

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
        table.serialize(serializer)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Hmm, D::Error> {
        let mut table = toml::Table::deserialize(deserializer)?;
        if !table.contains_key("a") {
            let first = table.remove("a_first");
            let band = table.remove("a_band");
            let (Some(toml::Value::Array(first)), Some(toml::Value::Array(band))) = (first, band)
            else {
                return Err(D::Error::custom(
                    "hmm: expected `a`, or `a_first` and `a_band`",
                ));
            };
            let n = band.len();
            if first.len() != n {
                return Err(D::Error::custom(format!(
                    "hmm.a_first: expected {n} entries (one per row of a_band), found {}",
                    first.len()
                )));
            }
            let mut rows = Vec::with_capacity(n);
            for (i, (f, b)) in first.iter().zip(band).enumerate() {
                let start = f
                    .as_integer()
                    .and_then(|x| usize::try_from(x).ok())
                    .ok_or_else(|| D::Error::custom(format!("hmm.a_first[{i}]: not a column")))?;
                let toml::Value::Array(b) = b else {
                    return Err(D::Error::custom(format!("hmm.a_band[{i}]: not an array")));
                };
                if start + b.len() > n {
                    return Err(D::Error::custom(format!(
                        "hmm.a_band[{i}]: {} entries from column {start} go past the {n} states",
                        b.len()
                    )));
                }
                let mut row = vec![toml::Value::Float(0.0); n];
                for (k, v) in b.into_iter().enumerate() {
                    row[start + k] = v;
                }
                rows.push(toml::Value::Array(row));
            }
            table.insert("a".into(), toml::Value::Array(rows));
        }
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| D::Error::custom(e.message().to_string()))
    }
}
