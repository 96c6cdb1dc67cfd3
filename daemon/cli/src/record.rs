//! `exoteach record [--out FILE]`: the tracking stream to CSV until SIGINT, SIGTERM or
//! `--seconds`, then on stderr what was lost (gaps in `seq`, the control cycle). The CSV is
//! `exoteach sim`'s `tracking.csv` plus `state_seq,stamp_ns` (columns: [`Recorder`]).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use exoteach_client::{Client, Tracking};
use shared_types::{Mode, TrackingSample};

use super::{CliError, CliResult, online};

/// Arguments of `exoteach record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Write the CSV here (complete only at the end: written aside, then renamed); default:
    /// standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The daemon's configuration file: its instance, shared-memory root, and robot, whose joint
    /// names head the columns.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The daemon's instance; overrides the file.
    #[arg(long)]
    pub instance: Option<String>,
    /// The robot (URDF) whose joint names head the columns; overrides the file's. Without
    /// either, the columns are `j0`, `j1`, ...
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// Stop after this many seconds instead of waiting for SIGINT or SIGTERM.
    #[arg(long)]
    pub seconds: Option<f64>,
}

/// The quantities of a tracking sample, in column order.
const QUANTITIES: [&str; 5] = ["q_des", "q", "dq_des", "dq", "tau"];

/// How many gaps the report lists one by one.
const GAPS_LISTED: usize = 10;

/// What the recorder saw: samples written, samples missing (gaps in `seq`), invalid samples.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Report {
    /// Samples written.
    pub written: u64,
    /// Samples missing between the first and the last one written.
    pub missing: u64,
    /// The first [`GAPS_LISTED`] gaps: (first missing `seq`, how many).
    pub gaps: Vec<(u64, u64)>,
    /// The number of gaps.
    pub gap_count: u64,
    /// Samples that broke a rule (not written).
    pub invalid: u64,
    /// Times `seq` went back (the daemon restarted).
    pub restarts: u64,
}

impl Report {
    /// The report printed on stderr at the end.
    pub fn summary(&self) -> String {
        let mut text = format!(
            "{} samples written, {} missing in {} gaps",
            self.written, self.missing, self.gap_count
        );
        if !self.gaps.is_empty() {
            let listed: Vec<String> = self
                .gaps
                .iter()
                .map(|(first, n)| format!("{n} from seq {first}"))
                .collect();
            let more = if self.gap_count > self.gaps.len() as u64 {
                ", ..."
            } else {
                ""
            };
            text.push_str(&format!(" ({}{more})", listed.join(", ")));
        }
        if self.invalid > 0 {
            text.push_str(&format!(", {} invalid samples skipped", self.invalid));
        }
        if self.restarts > 0 {
            text.push_str(&format!(
                ", sequence restarted {} times (daemon restart?)",
                self.restarts
            ));
        }
        text
    }
}

/// Writes tracking samples as CSV rows (`cycle,t,mode`, `<joint>.<q_des|q|dq_des|dq|tau>` per
/// joint, `state_seq,stamp_ns`; SI units, shortest decimals that read back exactly) and counts gaps.
pub struct Recorder<W: Write> {
    out: W,
    names: Option<Vec<String>>,
    header_written: bool,
    last_seq: Option<u64>,
    report: Report,
    line: String,
}

impl<W: Write> Recorder<W> {
    /// A recorder writing to `out`; `names` head the columns (their number must be the samples'
    /// joint count), or `None` for `j0`, `j1`, ... from the first sample.
    pub fn new(out: W, names: Option<Vec<String>>) -> Self {
        Recorder {
            out,
            names,
            header_written: false,
            last_seq: None,
            report: Report::default(),
            line: String::with_capacity(1024),
        }
    }

    fn header(&mut self, count: usize) -> std::io::Result<()> {
        let names = self
            .names
            .get_or_insert_with(|| (0..count).map(|i| format!("j{i}")).collect());
        let mut line = String::from("cycle,t,mode");
        for quantity in QUANTITIES {
            for name in names.iter() {
                line.push_str(&format!(",{name}.{quantity}"));
            }
        }
        line.push_str(",state_seq,stamp_ns\n");
        self.header_written = true;
        self.out.write_all(line.as_bytes())
    }

    /// Writes the header now if the joint names are known (so that an empty recording is still
    /// a valid CSV).
    pub fn start(&mut self) -> std::io::Result<()> {
        match &self.names {
            Some(names) => {
                let count = names.len();
                self.header(count)
            }
            None => Ok(()),
        }
    }

    /// Accounts for one received message (`Err`: it broke a validation rule).
    pub fn sample(&mut self, sample: Result<&TrackingSample, ()>) -> Result<(), CliError> {
        let Ok(sample) = sample else {
            self.report.invalid += 1;
            return Ok(());
        };
        let count = sample.count as usize;
        if !self.header_written {
            self.header(count)?;
        }
        let expected = self.names.as_ref().map_or(count, Vec::len);
        if count != expected {
            return Err(CliError {
                message: format!(
                    "tracking sample {}: {count} joints, but the columns are for {expected} \
                     (another robot on this instance?)",
                    sample.seq
                ),
            });
        }
        match self.last_seq {
            Some(last) if sample.seq > last + 1 => {
                let lost = sample.seq - last - 1;
                self.report.missing += lost;
                self.report.gap_count += 1;
                if self.report.gaps.len() < GAPS_LISTED {
                    self.report.gaps.push((last + 1, lost));
                }
            }
            Some(last) if sample.seq <= last => self.report.restarts += 1,
            _ => {}
        }
        self.last_seq = Some(sample.seq);
        self.line.clear();
        use std::fmt::Write as _;
        let mode = Mode::try_from(sample.mode).map_or("unknown", Mode::name);
        let _ = write!(
            self.line,
            "{},{}.{:09},{mode}",
            sample.seq,
            sample.sim_time_ns / 1_000_000_000,
            sample.sim_time_ns % 1_000_000_000
        );
        for values in [
            &sample.q_des,
            &sample.q,
            &sample.dq_des,
            &sample.dq,
            &sample.tau,
        ] {
            for v in &values[..count] {
                let _ = write!(self.line, ",{v}");
            }
        }
        let _ = writeln!(self.line, ",{},{}", sample.state_seq, sample.stamp_ns);
        self.out.write_all(self.line.as_bytes())?;
        self.report.written += 1;
        Ok(())
    }

    /// Flushes what is buffered.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    /// Flushes and returns the report and the writer.
    pub fn finish(mut self) -> std::io::Result<(Report, W)> {
        self.out.flush()?;
        Ok((self.report, self.out))
    }
}

/// Receives everything the subscriber holds.
fn drain<W: Write>(tracking: &Tracking, recorder: &mut Recorder<W>) -> Result<bool, CliError> {
    let mut any = false;
    while let Some(message) = tracking.receive()? {
        any = true;
        recorder.sample(message.as_ref().map_err(|_| ()))?;
    }
    Ok(any)
}

fn joint_names(urdf: &Path) -> Result<Vec<String>, CliError> {
    let model = sim_plant::urdf::from_file(urdf)?;
    Ok(model.joint_names().to_vec())
}

/// The longest `--seconds` (about 30 years: any longer is a mistake, and would overflow the clock).
const MAX_SECONDS: f64 = 1e9;

/// Runs `exoteach record`.
pub fn run(args: Args) -> CliResult {
    if let Some(s) = args.seconds
        && !(s.is_finite() && s > 0.0 && s <= MAX_SECONDS)
    {
        return Err(CliError {
            message: format!(
                "--seconds {s:?}: must be a positive number of seconds, at most {MAX_SECONDS:e}"
            ),
        });
    }
    let (settings, config) = online::instance(args.config.as_deref(), args.instance.as_deref())?;
    let names = args
        .urdf
        .as_deref()
        .or(config.as_ref().map(|c| c.robot.as_path()))
        .map(joint_names)
        .transpose()?;
    // Before the subscriber exists: a stop request from then on ends the recording cleanly.
    shared_types::signals::catch_stop()?;
    let client = Client::builder(settings)
        .node_name(&format!("exoteach-record-{}", std::process::id()))
        .create()?;
    let tracking = client.tracking()?;

    // A file is written under a temporary name and renamed when complete.
    let (out, temp): (Box<dyn Write>, Option<PathBuf>) = match &args.out {
        Some(path) => {
            let temp = path.with_file_name(format!(
                ".{}.partial",
                path.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            ));
            let file = std::fs::File::create(&temp).map_err(|e| CliError {
                message: format!("{}: {e}", temp.display()),
            })?;
            (Box::new(file), Some(temp))
        }
        None => (Box::new(std::io::stdout().lock()), None),
    };
    let mut recorder = Recorder::new(BufWriter::with_capacity(1 << 16, out), names);
    recorder.start()?;
    tracing::info!(
        "exoteach record: recording instance {:?} to {}; Ctrl-C stops",
        client.settings().instance(),
        args.out
            .as_ref()
            .map_or("standard output".into(), |p| p.display().to_string())
    );
    let end = args
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    let mut last_flush = Instant::now();
    while shared_types::signals::received().is_none() && end.is_none_or(|end| Instant::now() < end)
    {
        if !drain(&tracking, &mut recorder)? {
            std::thread::sleep(Duration::from_millis(1));
        }
        if last_flush.elapsed() > Duration::from_millis(200) {
            recorder.flush()?;
            last_flush = Instant::now();
        }
    }
    // What arrived before the stop request is still in the buffer: keep it.
    drain(&tracking, &mut recorder)?;
    let (report, out) = recorder.finish()?;
    let file = out.into_inner().map_err(|e| CliError {
        message: format!("flush: {}", e.error()),
    })?;
    drop(file);
    if let (Some(temp), Some(path)) = (temp, &args.out) {
        std::fs::rename(&temp, path).map_err(|e| CliError {
            message: format!("{}: {e}", path.display()),
        })?;
    }
    eprintln!("exoteach record: {}", report.summary());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64, count: u32) -> TrackingSample {
        let mut s = TrackingSample {
            seq,
            state_seq: seq + 100,
            stamp_ns: 5,
            sim_time_ns: seq * 1_000_000 + 7,
            mode: Mode::Play.as_u32(),
            count,
            ..TrackingSample::default()
        };
        for j in 0..count as usize {
            s.q_des[j] = 0.1 * seq as f64 + j as f64;
            s.q[j] = -1.0 / 3.0;
            s.tau[j] = 1e-300;
        }
        s
    }

    #[test]
    fn rows_follow_the_header_and_values_read_back_exactly() {
        let names = vec!["a".to_string(), "b".to_string()];
        let mut recorder = Recorder::new(Vec::new(), Some(names));
        recorder.start().unwrap();
        recorder.sample(Ok(&sample(3, 2))).unwrap();
        let (report, out) = recorder.finish().unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "cycle,t,mode,a.q_des,b.q_des,a.q,b.q,a.dq_des,b.dq_des,a.dq,b.dq,a.tau,b.tau,\
             state_seq,stamp_ns"
        );
        let fields: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(fields.len(), 15);
        assert_eq!(&fields[..3], &["3", "0.003000007", "play"]);
        assert_eq!(fields[3].parse::<f64>().unwrap(), 0.1 * 3.0);
        assert_eq!(fields[5].parse::<f64>().unwrap(), -1.0 / 3.0);
        assert_eq!(fields[12].parse::<f64>().unwrap(), 1e-300);
        assert_eq!(&fields[13..], &["103", "5"]);
        assert_eq!(report.written, 1);
        assert_eq!(report.missing, 0);
    }

    #[test]
    fn gaps_in_seq_are_counted_and_listed() {
        let mut recorder = Recorder::new(Vec::new(), None);
        for seq in (10..20).chain(25..30).chain([31, 40]) {
            recorder.sample(Ok(&sample(seq, 3))).unwrap();
        }
        recorder.sample(Err(())).unwrap();
        recorder.sample(Ok(&sample(2, 3))).unwrap(); // the daemon restarted
        let (report, out) = recorder.finish().unwrap();
        assert_eq!(report.written, 18);
        assert_eq!(report.missing, 5 + 1 + 8);
        assert_eq!(report.gaps, vec![(20, 5), (30, 1), (32, 8)]);
        assert_eq!(report.gap_count, 3);
        assert_eq!(report.invalid, 1);
        assert_eq!(report.restarts, 1);
        let summary = report.summary();
        assert!(summary.contains("14 missing in 3 gaps"), "{summary}");
        assert!(summary.contains("5 from seq 20"), "{summary}");
        let text = String::from_utf8(out).unwrap();
        assert!(text.starts_with("cycle,t,mode,j0.q_des,j1.q_des,j2.q_des,j0.q,"));
        assert_eq!(text.lines().count(), 1 + 18);
    }

    #[test]
    fn a_joint_count_other_than_the_columns_is_an_error() {
        let mut recorder = Recorder::new(Vec::new(), Some(vec!["a".into()]));
        recorder.start().unwrap();
        let err = recorder.sample(Ok(&sample(1, 2))).unwrap_err();
        assert!(err.message.contains("2 joints"), "{}", err.message);
    }
}
