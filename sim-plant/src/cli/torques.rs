//! The torque profile of `exoteach-plant simulate`: CSV `t,<joint names>`, each row held until
//! the next; its rules are in sim-plant/README.md, and each error names the file, line and rule.

/// Why a torque file was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {rule}")]
pub struct CsvError {
    /// The file.
    pub file: String,
    /// The line (1-based).
    pub line: usize,
    /// The rule broken.
    pub rule: String,
}

/// A piecewise-constant torque profile in the model's joint order.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueProfile {
    /// Row times (s), strictly increasing from 0.
    pub t: Vec<f64>,
    /// Row torques (N m), one entry per model joint, in the model's order.
    pub tau: Vec<Vec<f64>>,
}

impl TorqueProfile {
    /// Parses `text` (named `file` in errors) for a robot with `joints` (model order).
    pub fn parse(text: &str, file: &str, joints: &[String]) -> Result<TorqueProfile, CsvError> {
        let err = |line: usize, rule: String| CsvError {
            file: file.to_string(),
            line,
            rule,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty());
        let (header_line, header) = lines.next().ok_or_else(|| {
            err(
                1,
                "the file is empty: expected a header `t,<joint names>`".into(),
            )
        })?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        if names.first() != Some(&"t") {
            return Err(err(
                header_line,
                format!("the header must start with `t`, got `{}`", names[0]),
            ));
        }
        // column_of[c] = the model joint of CSV column c + 1.
        let mut column_of = Vec::with_capacity(names.len() - 1);
        for name in &names[1..] {
            let Some(j) = joints.iter().position(|n| n == name) else {
                return Err(err(
                    header_line,
                    format!(
                        "column `{name}` is not a joint of the robot (joints: {})",
                        joints.join(", ")
                    ),
                ));
            };
            if column_of.contains(&j) {
                return Err(err(header_line, format!("column `{name}` appears twice")));
            }
            column_of.push(j);
        }
        if let Some(missing) = joints
            .iter()
            .enumerate()
            .find(|(j, _)| !column_of.contains(j))
        {
            return Err(err(
                header_line,
                format!("joint `{}` has no column", missing.1),
            ));
        }
        let mut profile = TorqueProfile {
            t: Vec::new(),
            tau: Vec::new(),
        };
        for (line, row) in lines {
            let fields: Vec<&str> = row.split(',').map(str::trim).collect();
            if fields.len() != names.len() {
                return Err(err(
                    line,
                    format!("expected {} fields, got {}", names.len(), fields.len()),
                ));
            }
            let mut values = Vec::with_capacity(fields.len());
            for (c, field) in fields.iter().enumerate() {
                match field.parse::<f64>() {
                    Ok(v) if v.is_finite() => values.push(v),
                    _ => {
                        return Err(err(
                            line,
                            format!("column `{}`: `{field}` is not a finite number", names[c]),
                        ));
                    }
                }
            }
            let t = values[0];
            match profile.t.last() {
                None if t != 0.0 => {
                    return Err(err(
                        line,
                        format!("the first row must be at t = 0 (got {t})"),
                    ));
                }
                Some(&prev) if t <= prev => {
                    return Err(err(
                        line,
                        format!("t must increase strictly: {t} after {prev}"),
                    ));
                }
                _ => {}
            }
            let mut tau = vec![0.0; joints.len()];
            for (c, &j) in column_of.iter().enumerate() {
                tau[j] = values[c + 1];
            }
            profile.t.push(t);
            profile.tau.push(tau);
        }
        if profile.t.is_empty() {
            return Err(err(header_line, "no data rows after the header".into()));
        }
        Ok(profile)
    }
}
