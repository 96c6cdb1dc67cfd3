//! The simulated patient: the teacher's human model (hand impedance, tremor, one hesitation)
//! wanting the task's path at P times the taught pace, optionally standing still in the middle;
//! its true phase along the skill, and what the two playbacks measured against it.

use serde::Serialize;
use shared_types::{MAX_JOINTS, TrackingSample};

use super::human::{Hesitation, Tremor, Variation, Warp};
use super::metrics::Errors;
use super::prng::Rng;
use super::task::Task;

/// Paces a patient may have, times the taught pace.
pub const PACE_RANGE: (f64, f64) = (0.25, 4.0);
/// Longest stop, seconds.
pub const MAX_STOP_S: f64 = 60.0;
/// The patient's own stream of the session's seed (the teacher's demonstrations use 0, 1, ...).
const PATIENT_STREAM: u64 = 1 << 32;
/// Samples of the skill and of the task's path the alignment compares.
const ALIGNMENT_POINTS: usize = 501;
/// Half-width of the alignment's smoothing, samples.
const ALIGNMENT_SMOOTHING: usize = 5;
/// Cost of a non-diagonal step of the alignment, rad^2: where both motions stand still it
/// breaks the ties towards equal progress.
const ALIGNMENT_STEP_COST: f64 = 1e-9;

/// What the patient wants (its pace and stop) and the assistance its follow playback asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatientPlan {
    /// Times the taught pace (the skill's duration).
    pub pace: f64,
    /// Seconds of standing still (0: no stop).
    pub stop_s: f64,
    /// When the stop begins, as a fraction of the motion time (0.5: in the middle).
    pub stop_at: f64,
    /// The follow playback's `assist` (0 transparent ..= 1 full tracking).
    pub assist: f64,
}

/// A plan outside what a patient can do; the message names the option.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PatientError {
    /// The pace is outside [`PACE_RANGE`].
    #[error(
        "--patient-pace {0}: must be between {lo} and {hi} (times the taught pace)",
        lo = PACE_RANGE.0,
        hi = PACE_RANGE.1
    )]
    Pace(f64),
    /// The stop is negative, not finite or longer than [`MAX_STOP_S`].
    #[error("--patient-stop {0}: must be a number of seconds from 0 to {MAX_STOP_S}")]
    Stop(f64),
    /// The stop does not begin inside the motion.
    #[error("--patient-stop-at {0}: must be a fraction of the motion time between 0 and 1")]
    StopAt(f64),
    /// The assistance is outside [0, 1].
    #[error("--patient-assist {0}: must be between 0 (transparent) and 1 (full tracking)")]
    Assist(f64),
}

impl PatientPlan {
    /// A plan, checked.
    pub fn new(
        pace: f64,
        stop_s: f64,
        stop_at: f64,
        assist: f64,
    ) -> Result<PatientPlan, PatientError> {
        if !(PACE_RANGE.0..=PACE_RANGE.1).contains(&pace) {
            return Err(PatientError::Pace(pace));
        }
        if !(0.0..=MAX_STOP_S).contains(&stop_s) {
            return Err(PatientError::Stop(stop_s));
        }
        if !(stop_at > 0.0 && stop_at < 1.0) {
            return Err(PatientError::StopAt(stop_at));
        }
        if !(0.0..=1.0).contains(&assist) {
            return Err(PatientError::Assist(assist));
        }
        Ok(PatientPlan {
            pace,
            stop_s,
            stop_at,
            assist,
        })
    }
}

/// The patient's phase along the skill over time: pace P/D outside its hesitation, standing
/// still for the stop from its point of the motion time.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// The motion's duration without the stop, seconds.
    motion: f64,
    /// The stop, seconds.
    stop_s: f64,
    /// When it begins, fraction of the motion time.
    stop_at: f64,
    warp: Warp,
}

impl Timing {
    /// The timing of `plan` for a skill lasting `skill_seconds`, with `hesitation`.
    pub fn new(plan: &PatientPlan, skill_seconds: f64, hesitation: &Hesitation) -> Timing {
        let paced = skill_seconds / plan.pace;
        let warp = Warp::new([(0.0, 0.0); 2], hesitation.in_motion_of(paced));
        Timing {
            // The hesitation costs time; elsewhere the phase rate is pace / skill_seconds.
            motion: paced / warp.mean_speed(),
            stop_s: plan.stop_s,
            stop_at: plan.stop_at,
            warp,
        }
    }

    /// Seconds from the start to the end of the motion, the stop included.
    pub fn duration(&self) -> f64 {
        self.motion + self.stop_s
    }

    /// When the patient stands still, seconds since its start (empty without a stop).
    pub fn stop(&self) -> std::ops::Range<f64> {
        let from = self.stop_at * self.motion;
        from..from + self.stop_s
    }

    /// The true phase s in [0, 1] and ds/dt at `t` seconds since the patient's start.
    pub fn phase(&self, t: f64) -> (f64, f64) {
        let stop = self.stop();
        if t < stop.start {
            self.warp.at(t, self.motion)
        } else if t < stop.end {
            (self.warp.phase(stop.start / self.motion), 0.0)
        } else {
            self.warp.at(t - self.stop_s, self.motion)
        }
    }
}

/// The task's phase at each phase of the skill: a dynamic-time-warping alignment of the skill's
/// mean trajectory with the task's path, smoothed and made strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    /// The task's phase at skill phase i / (len - 1).
    table: Vec<f64>,
}

impl Alignment {
    /// The alignment of the skill (`skill(s, q)` writes q*(s)) with the path of `task`.
    pub fn new(task: &Task, skill: &mut dyn FnMut(f64, &mut [f64])) -> Alignment {
        let m = ALIGNMENT_POINTS;
        let n = task.n_joints();
        let at = |i: usize| i as f64 / (m - 1) as f64;
        let sample = |f: &mut dyn FnMut(f64, &mut [f64])| -> Vec<Vec<f64>> {
            (0..m)
                .map(|i| {
                    let mut q = vec![0.0; n];
                    f(at(i), &mut q);
                    q
                })
                .collect()
        };
        let skill_q = sample(skill);
        let path_q = sample(&mut |s, q| q.copy_from_slice(&task.posture(s)));
        let cost = |i: usize, j: usize| -> f64 {
            (0..n).map(|k| (skill_q[i][k] - path_q[j][k]).powi(2)).sum()
        };
        // Accumulated cost, row-major (skill index i, path index j).
        let mut total = vec![f64::INFINITY; m * m];
        total[0] = cost(0, 0);
        for i in 0..m {
            for j in 0..m {
                if i == 0 && j == 0 {
                    continue;
                }
                let mut best = f64::INFINITY;
                if i > 0 && j > 0 {
                    best = total[(i - 1) * m + j - 1];
                }
                if i > 0 {
                    best = best.min(total[(i - 1) * m + j] + ALIGNMENT_STEP_COST);
                }
                if j > 0 {
                    best = best.min(total[i * m + j - 1] + ALIGNMENT_STEP_COST);
                }
                total[i * m + j] = cost(i, j) + best;
            }
        }
        // Back from the two ends: the mean path index matched to each skill index.
        let (mut sum, mut count) = (vec![0.0; m], vec![0usize; m]);
        let (mut i, mut j) = (m - 1, m - 1);
        loop {
            sum[i] += j as f64;
            count[i] += 1;
            if i == 0 && j == 0 {
                break;
            }
            let diagonal = if i > 0 && j > 0 {
                total[(i - 1) * m + j - 1]
            } else {
                f64::INFINITY
            };
            let up = if i > 0 {
                total[(i - 1) * m + j] + ALIGNMENT_STEP_COST
            } else {
                f64::INFINITY
            };
            let left = if j > 0 {
                total[i * m + j - 1] + ALIGNMENT_STEP_COST
            } else {
                f64::INFINITY
            };
            if diagonal <= up && diagonal <= left {
                (i, j) = (i - 1, j - 1);
            } else if up <= left {
                i -= 1;
            } else {
                j -= 1;
            }
        }
        let matched: Vec<f64> = (0..m).map(|i| sum[i] / count[i] as f64).collect();
        let w = ALIGNMENT_SMOOTHING;
        let mut table: Vec<f64> = (0..m)
            .map(|i| {
                let (lo, hi) = (i.saturating_sub(w), (i + w).min(m - 1));
                matched[lo..=hi].iter().sum::<f64>() / (hi - lo + 1) as f64 / (m - 1) as f64
            })
            .collect();
        // Ends pinned, strictly increasing in between (a tiny slope where the match is flat).
        table[0] = 0.0;
        table[m - 1] = 1.0;
        let floor = 1e-6 / (m - 1) as f64;
        for i in 1..m {
            table[i] = table[i].max(table[i - 1] + floor).min(1.0);
        }
        table[m - 1] = 1.0;
        Alignment { table }
    }

    /// The task's phase and its derivative with respect to the skill's phase at `s` (clamped).
    pub fn at(&self, s: f64) -> (f64, f64) {
        let last = self.table.len() - 1;
        let x = s.clamp(0.0, 1.0) * last as f64;
        let i = (x.floor() as usize).min(last - 1);
        let slope = self.table[i + 1] - self.table[i];
        (self.table[i] + (x - i as f64) * slope, slope * last as f64)
    }
}

/// The patient of one session: where its hand wants the arm at each moment.
#[derive(Debug, Clone)]
pub struct Patient {
    task: Task,
    timing: Timing,
    alignment: Alignment,
    tremor: Tremor,
    hesitation: Hesitation,
}

impl Patient {
    /// The patient of `plan` for the skill of `task` lasting `skill_seconds` (`skill(s, q)`
    /// writes its q*(s)), its hesitation and tremor drawn from `seed`.
    pub fn new(
        plan: &PatientPlan,
        seed: u64,
        task: &Task,
        skill_seconds: f64,
        skill: &mut dyn FnMut(f64, &mut [f64]),
    ) -> Patient {
        let variation = Variation::default();
        let mut rng = Rng::fork(seed, PATIENT_STREAM);
        let hesitation = Hesitation::draw(&mut rng, &variation);
        let tremor = Tremor::draw(&mut rng, &variation, task.n_joints());
        Patient {
            task: task.clone(),
            timing: Timing::new(plan, skill_seconds, &hesitation),
            alignment: Alignment::new(task, skill),
            tremor,
            hesitation,
        }
    }

    /// Its timing.
    pub fn timing(&self) -> &Timing {
        &self.timing
    }

    /// Its hesitation.
    pub fn hesitation(&self) -> &Hesitation {
        &self.hesitation
    }

    /// The intended posture and velocity at `t` seconds since its start (before it: the start
    /// posture), tremor included; returns the true phase.
    pub fn reference(&self, t: f64, q: &mut [f64], dq: &mut [f64]) -> f64 {
        let (s, ds_dt) = self.timing.phase(t);
        let (sigma, dsigma_ds) = self.alignment.at(s);
        self.task.eval(sigma, q, dq);
        for v in dq.iter_mut() {
            *v *= dsigma_ds * ds_dt;
        }
        self.tremor.add(t, q, dq);
        s
    }
}

/// One cycle of a patient playback: the truth and the hand's torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatientCycle {
    /// The cycle (the state's sequence number).
    pub cycle: u64,
    /// The patient's true phase.
    pub phase: f64,
    /// Whether the patient stands still (its stop).
    pub standing_still: bool,
    /// The hand's torque on each joint, N m.
    pub tau: [f64; MAX_JOINTS],
}

/// One playback to the patient: its cycles from the patient's start to its end.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PatientPlayback {
    /// Played with follow.
    pub follow: bool,
    /// The playback's first cycle (the daemon's approach begins).
    pub from: u64,
    /// The patient's first cycle (the approach has ended).
    pub start: u64,
    /// The cycles measured, from `start` on.
    pub cycles: Vec<PatientCycle>,
    /// The playback was still on when the patient had long finished, and was stopped.
    pub cut: bool,
}

/// What one playback did to the patient.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlaybackFigures {
    /// The hand's torque, RMS over the measured cycles and all joints, N m.
    pub interaction_rms_nm: f64,
    /// Its largest magnitude on any joint, N m.
    pub interaction_max_nm: f64,
    /// The reference minus the arm, q* - q, RMS over the cycles recorded and all joints, rad.
    pub tracking_rms_rad: f64,
}

/// The follow playback's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Following {
    /// What every playback reports.
    #[serde(flatten)]
    pub playback: PlaybackFigures,
    /// RMS of the estimated minus the true phase (fractions of the skill).
    pub phase_error_rms: f64,
    /// How far the reference's phase advanced while the patient stood still (0 without a stop).
    pub advance_during_stop: f64,
}

/// The `patient` object of the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PatientSummary {
    /// Times the taught pace.
    pub pace: f64,
    /// The stop, seconds.
    pub stop_s: f64,
    /// When it begins, fraction of the motion time.
    pub stop_at: f64,
    /// The follow playback's assistance.
    pub assist: f64,
    /// The fixed-pace playback.
    pub fixed: PlaybackFigures,
    /// The follow playback.
    pub follow: Following,
    /// SHA-256 of the two playbacks' logs (patient.csv).
    pub digest: String,
}

impl PatientPlayback {
    /// Its figures over the first `n` joints, against the daemon's `samples`.
    pub fn figures(&self, n: usize, samples: &[TrackingSample]) -> PlaybackFigures {
        let (mut torque, mut tracking) = (Errors::default(), Errors::default());
        for c in &self.cycles {
            for tau in &c.tau[..n] {
                torque.add(*tau);
            }
        }
        for s in self.joined(samples).into_iter().flatten() {
            for j in 0..n {
                tracking.add(s.q_des[j] - s.q[j]);
            }
        }
        PlaybackFigures {
            interaction_rms_nm: torque.rms(),
            interaction_max_nm: torque.max,
            tracking_rms_rad: tracking.rms(),
        }
    }

    /// The daemon's sample for each measured cycle (`None` where none was recorded), from
    /// `samples` in cycle order.
    pub fn joined<'a>(&self, samples: &'a [TrackingSample]) -> Vec<Option<&'a TrackingSample>> {
        self.cycles
            .iter()
            .map(|c| {
                let i = samples.partition_point(|s| s.state_seq < c.cycle);
                samples.get(i).filter(|s| s.state_seq == c.cycle)
            })
            .collect()
    }

    /// The follow figures against the daemon's `samples`: the estimate's error over the
    /// cycles with an estimate, and the reference's advance over the stop.
    pub fn following(&self, n: usize, samples: &[TrackingSample]) -> Following {
        let joined = self.joined(samples);
        let mut error = Errors::default();
        let mut stop: Option<(f64, f64)> = None;
        for (c, s) in self.cycles.iter().zip(&joined) {
            let Some(s) = s else { continue };
            if s.phase_estimate >= 0.0 {
                error.add(s.phase_estimate - c.phase);
            }
            if c.standing_still {
                let (_, most) = stop.get_or_insert((s.phase, s.phase));
                *most = most.max(s.phase);
            }
        }
        Following {
            playback: self.figures(n, samples),
            // No estimate at all is no figure (null in the summary), not a perfect one.
            phase_error_rms: if error.count == 0 {
                f64::NAN
            } else {
                error.rms()
            },
            advance_during_stop: stop.map_or(0.0, |(first, most)| most - first),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::TaskKind;

    const NO_HESITATION: Hesitation = Hesitation {
        at: 0.5,
        seconds: 0.1,
        depth: 0.0,
    };

    #[test]
    fn pace_p_gives_a_phase_rate_of_p_over_the_skills_duration() {
        for pace in [0.25, 0.6, 1.0, 1.5, 4.0] {
            let plan = PatientPlan::new(pace, 0.0, 0.5, 1.0).unwrap();
            let timing = Timing::new(&plan, 3.2, &NO_HESITATION);
            assert!((timing.duration() - 3.2 / pace).abs() < 1e-12);
            for t in [0.01, 0.3, 0.5, 0.77] {
                let t = t * timing.duration();
                let (s, rate) = timing.phase(t);
                assert!((rate - pace / 3.2).abs() < 1e-12, "{pace} {t}");
                assert!((s - pace * t / 3.2).abs() < 1e-9, "{pace} {t}: {s}");
            }
            assert_eq!(timing.phase(-1.0), (0.0, 0.0));
            assert_eq!(timing.phase(timing.duration() + 0.1), (1.0, 0.0));
        }
        // A hesitation slows the phase where it is and costs time; away from it the rate is P/D.
        let plan = PatientPlan::new(0.8, 0.0, 0.5, 1.0).unwrap();
        let hesitation = Hesitation {
            at: 0.3,
            seconds: 0.1,
            depth: 0.7,
        };
        let timing = Timing::new(&plan, 4.0, &hesitation);
        assert!(timing.duration() > 5.0);
        let (_, at_dip) = timing.phase(0.3 * timing.duration());
        let (_, far) = timing.phase(0.8 * timing.duration());
        assert!((far - 0.8 / 4.0).abs() < 1e-9, "{far}");
        assert!(at_dip < 0.4 * far);
    }

    #[test]
    fn the_stop_holds_the_phase_still_for_its_seconds() {
        let plan = PatientPlan::new(1.25, 1.5, 0.5, 1.0).unwrap();
        let timing = Timing::new(&plan, 4.0, &NO_HESITATION);
        let motion = 4.0 / 1.25;
        assert!((timing.duration() - (motion + 1.5)).abs() < 1e-12);
        let stop = timing.stop();
        assert!(
            (stop.start - 0.5 * motion).abs() < 1e-12
                && (stop.end - stop.start - 1.5).abs() < 1e-12
        );
        let (held, _) = timing.phase(stop.start);
        assert!((held - 0.5).abs() < 1e-9);
        let mut t = stop.start;
        while t < stop.end {
            assert_eq!(timing.phase(t), (held, 0.0));
            t += 1e-3;
        }
        // After the stop it goes on from where it stood, at its pace.
        let (after, rate) = timing.phase(stop.end + 0.2);
        assert!((after - (0.5 + 1.25 * 0.2 / 4.0)).abs() < 1e-9);
        assert!((rate - 1.25 / 4.0).abs() < 1e-12);
        // Elsewhere in the motion: from 0.3 of its motion time, at phase 0.3 without a hesitation.
        let early = Timing::new(
            &PatientPlan::new(1.25, 1.5, 0.3, 1.0).unwrap(),
            4.0,
            &NO_HESITATION,
        );
        assert!((early.stop().start - 0.3 * motion).abs() < 1e-12);
        let (held, rate) = early.phase(early.stop().start + 0.7);
        assert!((held - 0.3).abs() < 1e-9 && rate == 0.0);
    }

    #[test]
    fn a_plan_outside_the_ranges_is_refused_naming_the_option() {
        for pace in [0.2, 4.5, f64::NAN, -1.0] {
            let e = PatientPlan::new(pace, 0.0, 0.5, 1.0)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("--patient-pace") && e.contains("0.25 and 4"),
                "{e}"
            );
        }
        for stop in [-0.1, f64::INFINITY, f64::NAN, 61.0] {
            let e = PatientPlan::new(1.0, stop, 0.5, 1.0)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("--patient-stop") && e.contains("seconds"),
                "{e}"
            );
        }
        for assist in [-0.1, 1.1, f64::NAN] {
            let e = PatientPlan::new(1.0, 0.0, 0.5, assist)
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("--patient-assist") && e.contains("between 0"),
                "{e}"
            );
        }
        for at in [0.0, 1.0, -0.2, f64::NAN] {
            let e = PatientPlan::new(1.0, 1.0, at, 1.0).unwrap_err().to_string();
            assert!(
                e.starts_with("--patient-stop-at") && e.contains("between 0 and 1"),
                "{e}"
            );
        }
        assert!(PatientPlan::new(1.0, 0.0, 0.5, 0.0).is_ok());
        assert!(PatientPlan::new(1.0, 0.0, 0.5, 1.0).is_ok());
    }

    #[test]
    fn the_alignment_recovers_a_known_warp_of_the_path() {
        // A skill that is the task's path under w(s) = s + 0.08 sin(pi s) gives w back.
        let warp = |s: f64| s + 0.08 * (std::f64::consts::PI * s).sin();
        for kind in [TaskKind::Reach, TaskKind::Circle] {
            let task = Task::new(kind);
            let alignment = Alignment::new(&task, &mut |s, q| {
                q.copy_from_slice(&task.posture(warp(s)));
            });
            let mut worst: f64 = 0.0;
            for i in 0..=100 {
                let s = i as f64 / 100.0;
                worst = worst.max((alignment.at(s).0 - warp(s)).abs());
            }
            assert!(worst < 0.01, "{kind}: {worst}");
            // Strictly increasing, from 0 to 1.
            assert_eq!(alignment.at(0.0).0, 0.0);
            assert_eq!(alignment.at(1.0).0, 1.0);
            assert!(alignment.table.windows(2).all(|w| w[1] > w[0]));
        }
    }

    #[test]
    fn the_patient_on_an_exact_skill_is_on_the_path_at_its_true_phase() {
        let task = Task::new(TaskKind::Reach);
        let plan = PatientPlan::new(0.8, 0.0, 0.5, 1.0).unwrap();
        let patient = Patient::new(&plan, 3, &task, 4.0, &mut |s, q| {
            q.copy_from_slice(&task.posture(s))
        });
        let (mut q, mut dq) = ([0.0; 4], [0.0; 4]);
        let amplitude = patient.tremor.amplitude;
        for t in [0.0, 1.0, 2.5, 4.0, 6.0] {
            let s = patient.reference(t, &mut q, &mut dq);
            let on_path = task.posture(s);
            for j in 0..4 {
                // The alignment of a skill with its own path is the identity up to its sampling.
                assert!(
                    (q[j] - on_path[j]).abs() < amplitude + 0.01,
                    "t {t} joint {j}"
                );
            }
        }
        // Its velocity is the derivative of its posture (finite differences, tremor included).
        let (mut a, mut b, mut scratch) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        let (t, h) = (2.1, 1e-6);
        patient.reference(t - h, &mut a, &mut scratch);
        patient.reference(t + h, &mut b, &mut scratch);
        patient.reference(t, &mut q, &mut dq);
        for j in 0..4 {
            let fd = (b[j] - a[j]) / (2.0 * h);
            assert!((fd - dq[j]).abs() < 1e-3 * (1.0 + dq[j].abs()), "joint {j}");
        }
    }

    fn sample(cycle: u64, phase: f64, estimate: f64) -> TrackingSample {
        let mut s = TrackingSample {
            state_seq: cycle,
            phase,
            phase_estimate: estimate,
            ..TrackingSample::default()
        };
        if cycle == 11 {
            s.q_des[0] = 0.01;
        }
        s
    }

    #[test]
    fn the_figures_are_rms_max_estimate_error_and_advance_over_the_stop() {
        let cycle = |cycle, phase, standing_still, tau: f64| {
            let mut t = [0.0; MAX_JOINTS];
            t[0] = tau;
            t[1] = -tau;
            PatientCycle {
                cycle,
                phase,
                standing_still,
                tau: t,
            }
        };
        let playback = PatientPlayback {
            follow: true,
            from: 5,
            start: 10,
            cycles: vec![
                cycle(10, 0.1, false, 3.0),
                cycle(11, 0.2, true, 4.0),
                cycle(12, 0.2, true, 0.0),
                cycle(13, 0.2, true, 0.0),
            ],
            cut: false,
        };
        // Cycle 12 has no sample; 13's estimate is missing (-1).
        let samples = [
            sample(9, 0.0, 0.0),
            sample(10, 0.05, 0.13),
            sample(11, 0.18, 0.16),
            sample(13, 0.21, -1.0),
        ];
        let f = playback.following(2, &samples);
        // Torques 3, -3, 4, -4 and four zeros: RMS sqrt(50 / 8) = 2.5.
        assert!((f.playback.interaction_rms_nm - 2.5).abs() < 1e-12);
        assert_eq!(f.playback.interaction_max_nm, 4.0);
        // q* - q of the recorded cycles 10, 11, 13: 0.01 on joint 0 of cycle 11 only.
        assert!((f.playback.tracking_rms_rad - (0.0001f64 / 6.0).sqrt()).abs() < 1e-12);
        // Errors 0.03 and -0.04: RMS sqrt((0.0009 + 0.0016) / 2).
        assert!((f.phase_error_rms - (0.00125f64).sqrt()).abs() < 1e-12);
        // The reference went from 0.18 to 0.21 while the patient stood still.
        assert!((f.advance_during_stop - 0.03).abs() < 1e-12);
        let moving = PatientPlayback {
            cycles: vec![cycle(10, 0.1, false, 1.0)],
            ..playback
        };
        assert_eq!(moving.following(2, &samples).advance_during_stop, 0.0);
        // Without any estimate there is no phase error to report.
        let fixed = [sample(10, 0.05, -1.0)];
        assert!(moving.following(2, &fixed).phase_error_rms.is_nan());
    }
}
