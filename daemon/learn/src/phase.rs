//! The phase model of a skill, what following the wearer reads: on a grid of phases s in 0..=1 of
//! the trimmed motion, each joint's spread (standard deviation) over the demonstrations, each
//! demonstration's time normalised linearly to its trimmed span (docs/method.md, "Following").

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::demo::Demo;
use super::stats::mean;

/// Phases of the grid training writes (cells 0.005 of the skill apart).
pub const PHASE_CELLS: usize = 201;

/// Most phases a skill file's grid may have: the control loop's fixed capacity, which the daemon
/// checks equal to `shared_types::MAX_PHASE_CELLS` when it is built (the learner depends on no
/// crate of ours).
pub const MAX_PHASE_CELLS: usize = 512;

/// The per-phase spread of the demonstrations, stored as the skill file's optional `[phase]`
/// table (a skill trained before it existed has none and plays at fixed pace only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseTable {
    /// Phases of the grid, evenly spaced from 0 to 1 (both included).
    pub cells: usize,
    /// `spread[j][k]`: the standard deviation of joint j's angle over the demonstrations at phase
    /// k / (cells - 1), rad.
    pub spread: Vec<Vec<f64>>,
}

impl PhaseTable {
    /// The table of `demos` (at least two), each restricted to its `kept` samples, on
    /// [`PHASE_CELLS`] phases.
    pub fn measure(demos: &[Demo], kept: &[Range<usize>]) -> PhaseTable {
        let joints = demos.first().map_or(0, |d| d.joints().len());
        let cells = PHASE_CELLS;
        let mut spread = vec![vec![0.0; cells]; joints];
        let mut values = vec![0.0; demos.len()];
        for (j, row) in spread.iter_mut().enumerate() {
            for (k, out) in row.iter_mut().enumerate() {
                let s = k as f64 / (cells - 1) as f64;
                for (value, (demo, range)) in values.iter_mut().zip(demos.iter().zip(kept)) {
                    *value = at_phase(demo.t(), demo.q(j), range, s);
                }
                let m = mean(values.iter().copied());
                let var = mean(values.iter().map(|v| (v - m).powi(2)));
                *out = var.sqrt();
            }
        }
        PhaseTable { cells, spread }
    }

    /// Checks the grid size, one row per joint of `joints` phases each, and finite spreads >= 0.
    pub fn check(&self, joints: usize) -> Result<(), String> {
        if !(2..=MAX_PHASE_CELLS).contains(&self.cells) {
            return Err(format!(
                "phase.cells = {}: must lie in 2..={MAX_PHASE_CELLS}",
                self.cells
            ));
        }
        if self.spread.len() != joints {
            return Err(format!(
                "phase.spread has {} rows for {joints} joints: must agree",
                self.spread.len()
            ));
        }
        for (j, row) in self.spread.iter().enumerate() {
            if row.len() != self.cells {
                return Err(format!(
                    "phase.spread[{j}] has {} values for {} cells: must agree",
                    row.len(),
                    self.cells
                ));
            }
            if let Some(k) = row.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(format!(
                    "phase.spread[{j}][{k}] = {}: must be finite and >= 0",
                    row[k]
                ));
            }
        }
        Ok(())
    }
}

/// The angle `q` (sampled at times `t`) at phase `s` of its `kept` span, linearly interpolated.
fn at_phase(t: &[f64], q: &[f64], kept: &Range<usize>, s: f64) -> f64 {
    let (first, last) = (kept.start, kept.end - 1);
    let time = t[first] + s * (t[last] - t[first]);
    // The last kept sample at or before `time`.
    let i = first
        + t[first..=last]
            .partition_point(|&x| x <= time)
            .saturating_sub(1);
    if i >= last {
        return q[last];
    }
    let w = (time - t[i]) / (t[i + 1] - t[i]);
    q[i] + w * (q[i + 1] - q[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(name: &str, seconds: f64, offset: f64) -> Demo {
        let t: Vec<f64> = (0..=(seconds * 100.0) as usize)
            .map(|l| l as f64 / 100.0)
            .collect();
        let q = t.iter().map(|t| t / seconds + offset).collect();
        Demo::new(name, vec!["elbow".into()], t, vec![q]).expect("demo")
    }

    #[test]
    fn the_spread_is_the_standard_deviation_at_each_phase() {
        // Two ramps of different durations 0.2 rad apart: at every phase they are 0.2 apart, so
        // the standard deviation is 0.1 everywhere, whatever their pace.
        let demos = [ramp("a", 2.0, 0.0), ramp("b", 3.0, 0.2)];
        let kept = [0..201, 0..301];
        let table = PhaseTable::measure(&demos, &kept);
        assert_eq!(table.cells, PHASE_CELLS);
        assert!(table.check(1).is_ok());
        for v in &table.spread[0] {
            assert!((v - 0.1).abs() < 1e-9, "{v}");
        }
    }

    #[test]
    fn only_the_kept_span_is_normalised() {
        // The same ramp, once with 50 resting samples before it that trimming removed.
        let a = ramp("a", 2.0, 0.0);
        let mut t: Vec<f64> = (0..50).map(|l| l as f64 / 100.0).collect();
        let mut q = vec![0.0; 50];
        t.extend(a.t().iter().map(|x| x + 0.5));
        q.extend_from_slice(a.q(0));
        let b = Demo::new("b", vec!["elbow".into()], t, vec![q]).expect("demo");
        let table = PhaseTable::measure(&[a, b], &[0..201, 50..251]);
        assert!(table.spread[0].iter().all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn a_malformed_table_names_the_rule() {
        let good = PhaseTable {
            cells: 3,
            spread: vec![vec![0.0, 0.1, 0.2]],
        };
        assert!(good.check(1).is_ok());
        let err = good.check(2).unwrap_err();
        assert!(err.contains("2 joints"), "{err}");
        let mut bad = good.clone();
        bad.spread[0][1] = f64::NAN;
        assert!(bad.check(1).unwrap_err().contains("phase.spread[0][1]"));
        let mut bad = good.clone();
        bad.spread[0].pop();
        assert!(bad.check(1).unwrap_err().contains("must agree"));
        let bad = PhaseTable {
            cells: 1,
            spread: vec![vec![0.0]],
        };
        assert!(bad.check(1).unwrap_err().contains("phase.cells"));
    }
}
