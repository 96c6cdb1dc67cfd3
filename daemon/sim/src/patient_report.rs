//! What `sim --patient-pace` writes about the patient: its log (patient.csv), its figure
//! (patient.svg: true, reference and estimated phase, and the interaction torque, of both
//! playbacks) and its section of report.md.

use std::fmt::Write as _;

use shared_types::TrackingSample;

use super::patient::{PatientPlayback, PatientSummary};
use super::svg::{Chart, Figure, Series, Style};

const TRUE_COLOR: &str = "#111111";
const REFERENCE_COLOR: &str = "#dd5533";
const ESTIMATE_COLOR: &str = "#4c72b0";
const JOINT_COLORS: [&str; 6] = [
    "#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860",
];

/// The name of a playback in files and figures.
fn name(playback: &PatientPlayback) -> &'static str {
    if playback.follow { "follow" } else { "fixed" }
}

/// One row per measured cycle of each playback: the truth, the daemon's phases, the hand's
/// torque, at full precision (`phase_estimate` -1: not following; empty: no sample recorded).
pub fn patient_csv(
    joints: &[String],
    dt: f64,
    playbacks: &[PatientPlayback],
    samples: &[TrackingSample],
) -> String {
    let mut out = String::from("playback,cycle,t,true_phase,phase,phase_estimate,standing_still");
    for joint in joints {
        let _ = write!(out, ",{joint}.tau_h");
    }
    out.push('\n');
    for playback in playbacks {
        for (c, s) in playback.cycles.iter().zip(playback.joined(samples)) {
            let t = (c.cycle - playback.start) as f64 * dt;
            let _ = write!(out, "{},{},{t:?},{:?},", name(playback), c.cycle, c.phase);
            if let Some(s) = s {
                let _ = write!(out, "{:?},{:?}", s.phase, s.phase_estimate);
            } else {
                out.push(',');
            }
            let _ = write!(out, ",{}", u8::from(c.standing_still));
            for tau in &c.tau[..joints.len()] {
                let _ = write!(out, ",{tau:?}");
            }
            out.push('\n');
        }
    }
    out
}

/// Per playback: the phases over time (top) and each joint's interaction torque (bottom).
pub fn patient_figure(
    title: &str,
    joints: &[String],
    dt: f64,
    playbacks: &[PatientPlayback],
    samples: &[TrackingSample],
) -> Figure {
    let mut phases = Vec::new();
    let mut torques = Vec::new();
    for playback in playbacks {
        let joined = playback.joined(samples);
        let time = |cycle: u64| (cycle - playback.start) as f64 * dt;
        let mut series = vec![Series {
            label: "patient (true)".into(),
            points: playback
                .cycles
                .iter()
                .map(|c| (time(c.cycle), c.phase))
                .collect(),
            style: Style::dashed(TRUE_COLOR, 2.0),
        }];
        let daemon = |pick: &dyn Fn(&TrackingSample) -> Option<f64>| -> Vec<(f64, f64)> {
            playback
                .cycles
                .iter()
                .zip(&joined)
                .filter_map(|(c, s)| s.and_then(pick).map(|v| (time(c.cycle), v)))
                .collect()
        };
        series.push(Series {
            label: "reference".into(),
            points: daemon(&|s| Some(s.phase)),
            style: Style::solid(REFERENCE_COLOR, 1.4),
        });
        let estimate = daemon(&|s| (s.phase_estimate >= 0.0).then_some(s.phase_estimate));
        if !estimate.is_empty() {
            series.push(Series {
                label: "estimated".into(),
                points: estimate,
                style: Style::solid(ESTIMATE_COLOR, 1.4),
            });
        }
        phases.push(Chart {
            title: format!("{}: phase of the skill", name(playback)),
            x_label: "time since the patient started (s)".into(),
            y_label: "phase".into(),
            series,
            equal_aspect: false,
        });
        torques.push(Chart {
            title: format!("{}: interaction torque", name(playback)),
            x_label: "time since the patient started (s)".into(),
            y_label: "torque (N m)".into(),
            series: joints
                .iter()
                .enumerate()
                .map(|(j, joint)| Series {
                    label: joint.clone(),
                    points: playback
                        .cycles
                        .iter()
                        .map(|c| (time(c.cycle), c.tau[j]))
                        .collect(),
                    style: Style::solid(JOINT_COLORS[j % JOINT_COLORS.len()], 1.0),
                })
                .collect(),
            equal_aspect: false,
        });
    }
    Figure {
        title: format!("{title}: the patient"),
        columns: phases.len().max(1),
        charts: phases.into_iter().chain(torques).collect(),
        cell: (460.0, 300.0),
    }
}

/// The report's section on the patient.
pub fn patient_section(p: &PatientSummary, playbacks: &[PatientPlayback]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "## The patient\n");
    let stop = if p.stop_s > 0.0 {
        format!(
            ", standing still for {:.2} s from {:.0} % of its motion time",
            p.stop_s,
            100.0 * p.stop_at
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "A simulated patient (the teacher's hand, tremor and a hesitation) wanted the task's \
         path at {} times the taught pace{stop}; the skill was played to it at the taught pace, \
         then following it (assist {}). Figures from the patient's start (the end of the daemon's approach) \
         to the later of its end and the playback's (docs/decisions.md, \"The simulated \
         patient\").\n",
        p.pace, p.assist
    );
    let _ = writeln!(
        out,
        "| playback | interaction RMS (N m) | interaction max (N m) | tracking q* - q RMS (rad) | phase error RMS | advance during the stop |\n|---|---:|---:|---:|---:|---:|"
    );
    let _ = writeln!(
        out,
        "| fixed pace | {:.3} | {:.3} | {:.5} | | |",
        p.fixed.interaction_rms_nm, p.fixed.interaction_max_nm, p.fixed.tracking_rms_rad
    );
    let f = &p.follow;
    let _ = writeln!(
        out,
        "| follow | {:.3} | {:.3} | {:.5} | {:.4} | {:.4} |\n",
        f.playback.interaction_rms_nm,
        f.playback.interaction_max_nm,
        f.playback.tracking_rms_rad,
        f.phase_error_rms,
        f.advance_during_stop
    );
    let ratio = f.playback.interaction_rms_nm / p.fixed.interaction_rms_nm;
    let _ = writeln!(
        out,
        "Follow over fixed interaction RMS: {ratio:.3}. Digest of patient.csv: `{}`.\n",
        p.digest
    );
    for playback in playbacks.iter().filter(|p| p.cut) {
        let _ = writeln!(
            out,
            "The {} playback had not ended well after the patient had; the patient stopped it.\n",
            name(playback)
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::patient::PatientCycle;
    use shared_types::MAX_JOINTS;

    fn playback(follow: bool) -> PatientPlayback {
        let cycle = |cycle, phase| {
            let mut tau = [0.0; MAX_JOINTS];
            tau[1] = -0.5;
            PatientCycle {
                cycle,
                phase,
                standing_still: cycle == 21,
                tau,
            }
        };
        PatientPlayback {
            follow,
            from: 10,
            start: 20,
            cycles: vec![cycle(20, 0.0), cycle(21, 0.25)],
            cut: false,
        }
    }

    #[test]
    fn the_log_has_a_row_per_measured_cycle_with_the_daemons_phases_where_recorded() {
        let joints = vec!["a".to_string(), "b".to_string()];
        let samples = [TrackingSample {
            state_seq: 21,
            phase: 0.125,
            phase_estimate: 0.25,
            ..TrackingSample::default()
        }];
        let csv = patient_csv(&joints, 1e-3, &[playback(true)], &samples);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines,
            [
                "playback,cycle,t,true_phase,phase,phase_estimate,standing_still,a.tau_h,b.tau_h",
                "follow,20,0.0,0.0,,,0,0.0,-0.5",
                "follow,21,0.001,0.25,0.125,0.25,1,0.0,-0.5",
            ]
        );
    }

    #[test]
    fn the_section_shows_both_playbacks_and_the_ratio_of_their_interaction() {
        use crate::patient::{Following, PlaybackFigures};
        let figures = |rms| PlaybackFigures {
            interaction_rms_nm: rms,
            interaction_max_nm: 2.0 * rms,
            tracking_rms_rad: 0.01,
        };
        let summary = PatientSummary {
            pace: 0.8,
            stop_s: 1.0,
            stop_at: 0.5,
            assist: 0.5,
            fixed: figures(8.0),
            follow: Following {
                playback: figures(2.0),
                phase_error_rms: 0.02,
                advance_during_stop: 0.01,
            },
            digest: "ab".into(),
        };
        let mut cut = playback(true);
        cut.cut = true;
        let text = patient_section(&summary, &[playback(false), cut]);
        assert!(text.contains(
            "at 0.8 times the taught pace, standing still for 1.00 s from 50 % of its motion time"
        ));
        assert!(text.contains("following it (assist 0.5)"));
        assert!(
            text.contains("| fixed pace | 8.000 | 16.000 | 0.01000 | | |"),
            "{text}"
        );
        assert!(text.contains("| follow | 2.000 | 4.000 | 0.01000 | 0.0200 | 0.0100 |"));
        assert!(text.contains("interaction RMS: 0.250"));
        assert!(text.contains("The follow playback had not ended"));
    }

    #[test]
    fn the_figure_has_a_phase_and_a_torque_chart_per_playback() {
        let joints = vec!["a".to_string(), "b".to_string()];
        let samples = [TrackingSample {
            state_seq: 21,
            phase: 0.125,
            ..TrackingSample::default()
        }];
        let figure = patient_figure(
            "t",
            &joints,
            1e-3,
            &[playback(false), playback(true)],
            &samples,
        );
        assert_eq!(figure.charts.len(), 4);
        assert_eq!(figure.columns, 2);
        // Without an estimate (-1) only the truth and the reference are drawn.
        assert_eq!(figure.charts[0].series.len(), 2);
        assert_eq!(figure.charts[0].series[1].points, vec![(0.001, 0.125)]);
        assert_eq!(figure.charts[3].series[1].points[1], (0.001, -0.5));
        assert!(roxmltree::Document::parse(&figure.to_svg()).is_ok());
    }
}
