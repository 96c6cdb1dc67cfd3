//! What `exoteach sim` says at the end: the one-line JSON summary and the report (Markdown).

use std::fmt::Write;

use serde::Serialize;

use super::patient::PatientSummary;

/// The figures of one run. The first nine fields are the contract of the `SUMMARY` line; the
/// rest says what was run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// RMS over the playback and all joints of q* - q, radians.
    pub tracking_rms_rad: f64,
    /// Largest |q* - q| over the playback, radians.
    pub tracking_max_rad: f64,
    /// RMS of the generated trajectory against the time-normalised demonstrations, radians.
    pub generated_vs_demos_rms_rad: f64,
    /// Number of demonstrations taught.
    pub demos: usize,
    /// Simulated time, seconds.
    pub sim_seconds: f64,
    /// Wall-clock time of the run (start of the children to the end of playback), seconds.
    pub wall_seconds: f64,
    /// sim_seconds / wall_seconds.
    pub speed: f64,
    /// Control cycles that missed their deadline (realtime; 0 in lockstep).
    pub overruns: u64,
    /// SHA-256 of the tracking log.
    pub digest: String,
    /// The baseline: RMS of the demonstrations' linear time-normalised mean against them, radians.
    pub mean_vs_demos_rms_rad: f64,
    /// The robot.
    pub robot: String,
    /// The task.
    pub task: String,
    /// The clock (lockstep or realtime).
    pub clock: String,
    /// The seed of the teacher's variations.
    pub seed: u64,
    /// The patient's playbacks (with `--patient-pace` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub patient: Option<PatientSummary>,
}

impl Summary {
    /// The last line `sim` prints: `SUMMARY {json}`.
    pub fn line(&self) -> String {
        // Serialising plain numbers and strings cannot fail; non-finite numbers become null.
        let json = serde_json::to_string(self).unwrap_or_else(|_| "{}".into());
        format!("SUMMARY {json}")
    }
}

/// One demonstration as the teacher performed it.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoNote {
    /// Duration of the recording, seconds.
    pub duration: f64,
    /// Rest before the motion, seconds.
    pub rest_start: f64,
    /// Duration of the motion, seconds.
    pub motion: f64,
    /// Rest after the motion, seconds.
    pub rest_end: f64,
    /// Where the hesitation was (fraction of the motion) and how deep (fraction of speed lost).
    pub hesitation: (f64, f64),
    /// Tremor frequency, hertz.
    pub tremor_hz: f64,
    /// Samples the daemon recorded.
    pub samples: usize,
}

/// Where the time of one control cycle goes, microseconds per cycle (lockstep).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleCost {
    /// Wall-clock time per simulated cycle over the whole session (training included).
    pub total_us: f64,
    /// Waiting for the next state after passing the hand's torque: the daemon's control update
    /// (which ran meanwhile) and the plant's integration step, with their hand-offs.
    pub state_us: f64,
    /// Waiting for the daemon's tracking sample of the previous cycle.
    pub tracking_us: f64,
    /// The teacher's own work: script, hand torque.
    pub teacher_us: f64,
    /// One integration step of the plant's dynamics, measured in this process on the same model.
    pub dynamics_us: f64,
    /// The controller's computation (q*(t), inverse dynamics, PD), measured in this process.
    pub control_us: f64,
}

impl CycleCost {
    /// What is neither computation nor the teacher: shared-memory hand-offs, wake-ups and waiting.
    pub fn handoffs_us(&self) -> f64 {
        (self.state_us - self.dynamics_us - self.control_us).max(0.0) + self.tracking_us
    }

    /// Whatever the session spent outside the cycles (the daemon's training, start-up).
    pub fn other_us(&self) -> f64 {
        (self.total_us - self.state_us - self.tracking_us - self.teacher_us).max(0.0)
    }
}

/// Everything the report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The command line that produced it.
    pub command: String,
    /// The figures.
    pub summary: Summary,
    /// The demonstrations.
    pub demos: Vec<DemoNote>,
    /// Seconds the daemon took to train.
    pub training_seconds: f64,
    /// Duration of the played trajectory, seconds.
    pub playback_seconds: f64,
    /// Where a cycle's time goes.
    pub cost: CycleCost,
    /// Files written, with a line each on what they hold.
    pub files: Vec<(String, String)>,
    /// Figures (SVG file names) to show.
    pub figures: Vec<String>,
    /// Anything the reader should know (warnings, fallbacks).
    pub notes: Vec<String>,
    /// The section on the patient's playbacks (Markdown), if there was a patient.
    pub patient: Option<String>,
}

impl Report {
    /// The report as Markdown.
    pub fn to_markdown(&self) -> String {
        let s = &self.summary;
        let deg = f64::to_degrees;
        let mut out = String::new();
        let _ = writeln!(out, "# exoteach sim: {} on {}\n", s.task, s.robot);
        let _ = writeln!(out, "    {}\n", self.command);
        let _ = writeln!(
            out,
            "A simulated human taught `{}` to the daemon by kinesthetic demonstration ({} times, \
             seed {}), the daemon learned it (Lloyd codebooks and a modified HMM per joint) and \
             played it back under PD control, with the plant, the daemon and the teacher in \
             separate processes on iceoryx2 ({} clock).\n",
            s.task, s.demos, s.seed, s.clock
        );
        let _ = writeln!(out, "## Results\n");
        let _ = writeln!(out, "| figure | radians | degrees |\n|---|---:|---:|");
        for (name, value) in [
            ("tracking error, RMS", s.tracking_rms_rad),
            ("tracking error, max", s.tracking_max_rad),
            (
                "generated vs time-normalised demos, RMS",
                s.generated_vs_demos_rms_rad,
            ),
            (
                "baseline: linear time-normalised mean vs demos, RMS",
                s.mean_vs_demos_rms_rad,
            ),
        ] {
            let _ = writeln!(out, "| {name} | {value:.5} | {:.3} |", deg(value));
        }
        let _ = writeln!(
            out,
            "\nSimulated {:.2} s in {:.2} s of wall time ({:.1}x real time); training took {:.2} s; \
             the playback lasted {:.2} s; {} overruns. Digest of the tracking log: `{}`.\n",
            s.sim_seconds,
            s.wall_seconds,
            s.speed,
            self.training_seconds,
            self.playback_seconds,
            s.overruns,
            s.digest
        );
        if let Some(section) = &self.patient {
            out.push_str(section);
        }
        let c = &self.cost;
        if c.state_us > 0.0 {
            let _ = writeln!(out, "## Where a lockstep cycle's time goes\n");
            let _ = writeln!(
                out,
                "Waiting is mostly neither computation nor the teacher: it is the hand-offs between \
                 the three polling processes on the machine's cores (context switches and \
                 shared-memory reads and writes, {:.1} us per cycle in all).\n",
                c.handoffs_us()
            );
            let _ = writeln!(out, "| part | us per cycle | share |\n|---|---:|---:|");
            for (name, value) in [
                (
                    "waiting for the next state (the daemon's command, then the plant's step)",
                    c.state_us,
                ),
                (
                    "- of which q*(t), inverse dynamics and PD (measured alone)",
                    c.control_us,
                ),
                (
                    "- of which one RK4 step of the dynamics (measured alone)",
                    c.dynamics_us,
                ),
                ("waiting for the daemon's tracking sample", c.tracking_us),
                ("teacher: script, hand torque", c.teacher_us),
                (
                    "outside the cycles (requests, training, start-up)",
                    c.other_us(),
                ),
                ("total", c.total_us),
            ] {
                let _ = writeln!(
                    out,
                    "| {name} | {value:.2} | {:.0} % |",
                    100.0 * value / c.total_us
                );
            }
            out.push('\n');
        }
        let _ = writeln!(out, "## Demonstrations\n");
        let _ = writeln!(
            out,
            "| # | recorded (s) | rest before (s) | motion (s) | rest after (s) | hesitation at, depth | tremor (Hz) | samples |\n|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for (i, d) in self.demos.iter().enumerate() {
            let _ = writeln!(
                out,
                "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} %, {:.0} % | {:.1} | {} |",
                i + 1,
                d.duration,
                d.rest_start,
                d.motion,
                d.rest_end,
                100.0 * d.hesitation.0,
                100.0 * d.hesitation.1,
                d.tremor_hz,
                d.samples
            );
        }
        if !self.figures.is_empty() {
            let _ = writeln!(out, "\n## Figures\n");
            for figure in &self.figures {
                let _ = writeln!(out, "![{figure}]({figure})\n");
            }
        }
        let _ = writeln!(out, "## Files\n");
        for (name, what) in &self.files {
            let _ = writeln!(out, "- `{name}`: {what}");
        }
        if !self.notes.is_empty() {
            let _ = writeln!(out, "\n## Notes\n");
            for note in &self.notes {
                let _ = writeln!(out, "- {note}");
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary() -> Summary {
        Summary {
            tracking_rms_rad: 0.001,
            tracking_max_rad: 0.004,
            generated_vs_demos_rms_rad: 0.02,
            demos: 5,
            sim_seconds: 40.0,
            wall_seconds: 0.5,
            speed: 80.0,
            overruns: 0,
            digest: "ab".repeat(32),
            mean_vs_demos_rms_rad: 0.025,
            robot: "exo4".into(),
            task: "reach".into(),
            clock: "lockstep".into(),
            seed: 1,
            patient: None,
        }
    }

    #[test]
    fn the_summary_line_is_summary_and_json_with_the_contract_fields() {
        let line = summary().line();
        let json = line.strip_prefix("SUMMARY ").expect("prefix");
        assert!(!json.contains('\n'));
        let value: serde_json::Value = serde_json::from_str(json).expect("JSON");
        for key in [
            "tracking_rms_rad",
            "tracking_max_rad",
            "generated_vs_demos_rms_rad",
            "demos",
            "sim_seconds",
            "wall_seconds",
            "speed",
            "overruns",
            "digest",
        ] {
            assert!(value.get(key).is_some(), "{key} missing");
        }
        assert_eq!(value["demos"], 5);
        // Without a patient the line has no patient object.
        assert!(value.get("patient").is_none());
        assert_eq!(value["tracking_rms_rad"], 0.001);
        // A non-finite figure is null, never invalid JSON.
        let mut odd = summary();
        odd.speed = f64::INFINITY;
        let json = odd.line();
        let value: serde_json::Value = serde_json::from_str(&json[8..]).expect("JSON");
        assert!(value["speed"].is_null());
    }

    #[test]
    fn the_report_shows_the_figures_in_degrees_and_the_cost_split() {
        let report = Report {
            command: "exoteach sim".into(),
            summary: summary(),
            demos: vec![DemoNote {
                duration: 5.0,
                rest_start: 0.5,
                motion: 3.8,
                rest_end: 0.7,
                hesitation: (0.4, 0.6),
                tremor_hz: 9.5,
                samples: 5000,
            }],
            training_seconds: 0.2,
            playback_seconds: 3.5,
            cost: CycleCost {
                total_us: 100.0,
                state_us: 40.0,
                tracking_us: 50.0,
                teacher_us: 5.0,
                dynamics_us: 3.0,
                control_us: 1.0,
            },
            files: vec![("joints.svg".into(), "the joints".into())],
            figures: vec!["joints.svg".into()],
            notes: vec![],
            patient: None,
        };
        let text = report.to_markdown();
        assert!(text.contains("| tracking error, RMS | 0.00100 | 0.057 |"));
        // Hand-offs: (40 - 3 - 1) + 50 = 86 us; outside the cycles: 100 - 95 = 5 us.
        assert!(text.contains("86.0 us per cycle in all"));
        assert!(text.contains(
            "| waiting for the next state (the daemon's command, then the plant's step) | 40.00 | 40 % |"
        ));
        assert!(
            text.contains("| outside the cycles (requests, training, start-up) | 5.00 | 5 % |")
        );
        assert!(text.contains("![joints.svg](joints.svg)"));
        assert!(text.contains("| 1 | 5.00 | 0.50 | 3.80 | 0.70 | 40 %, 60 % | 9.5 | 5000 |"));
    }
}
