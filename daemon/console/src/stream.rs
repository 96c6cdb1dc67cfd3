//! The live stream: a thread reads the status and the tracking samples like any other reader,
//! decimates them and broadcasts one JSON frame per [`FRAME_PERIOD`]; a browser that cannot keep
//! up loses frames, and nothing waits for it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use exoteach_client::{
    Client, ClientError, DaemonStatus, SkillInfo, StatusStream, Tracking, TrackingSample,
    status_json,
};
use serde::Serialize;
use tokio::sync::broadcast;

use super::{ConsoleError, Settings};

/// How often a frame goes out: 40 a second.
pub const FRAME_PERIOD: Duration = Duration::from_millis(25);
/// The plot's spacing of samples, simulated ns: 100 a second.
pub const TRACE_PERIOD_NS: u64 = 10_000_000;
/// At most this many samples in one frame (the newest, after a pause of the stream).
const MAX_PER_FRAME: usize = 50;
/// Without a new status for this long the daemon counts as gone.
const DAEMON_SILENCE: Duration = Duration::from_secs(1);
/// How often the skills are asked for again, and the services looked for while there are none.
const SLOW_PERIOD: Duration = Duration::from_millis(500);
/// Frames kept for a browser that is behind; older ones are dropped.
const FRAMES_KEPT: usize = 4;

/// One tracking sample as the page plots it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlotSample {
    /// Simulated time, s.
    pub t: f64,
    /// Measured joint angles, rad.
    pub q: Vec<f64>,
    /// Desired joint angles, rad.
    pub q_des: Vec<f64>,
}

/// Keeps one tracking sample per [`TRACE_PERIOD_NS`] of simulated time and counts the samples
/// the gateway's reader lost (gaps in `seq`).
#[derive(Debug, Default)]
pub struct Decimator {
    next_ns: Option<u64>,
    last_seq: Option<u64>,
    lost: u64,
    kept: Vec<PlotSample>,
}

impl Decimator {
    /// Takes `sample` if it is the first of its plot period.
    pub fn offer(&mut self, sample: &TrackingSample) {
        if let Some(last) = self.last_seq
            && sample.seq > last + 1
        {
            self.lost += sample.seq - last - 1;
        }
        self.last_seq = Some(sample.seq);
        let t = sample.sim_time_ns;
        // Time that went backwards (a new plant) starts over.
        let due = self
            .next_ns
            .is_none_or(|next| t >= next || t + 2 * TRACE_PERIOD_NS < next);
        if due {
            let n = (sample.count as usize).min(sample.q.len());
            self.kept.push(PlotSample {
                t: t as f64 * 1e-9,
                q: sample.q[..n].to_vec(),
                q_des: sample.q_des[..n].to_vec(),
            });
            self.next_ns = Some(t + TRACE_PERIOD_NS);
        }
    }

    /// The samples kept since the last call (the newest [`MAX_PER_FRAME`]).
    pub fn take(&mut self) -> Vec<PlotSample> {
        let skip = self.kept.len().saturating_sub(MAX_PER_FRAME);
        self.kept.drain(..).skip(skip).collect()
    }

    /// Samples lost so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }
}

/// The stream's thread and its broadcast; dropping it stops the thread.
pub struct Frames {
    sender: broadcast::Sender<Arc<str>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Frames {
    /// Starts the thread with a client of its own.
    pub fn start(settings: &Settings) -> Result<Frames, ConsoleError> {
        let client = Client::builder(settings.ipc.clone())
            .node_name(&format!("exoteach-console-{}-stream", std::process::id()))
            .timeout(settings.timeout)
            .create()?;
        let (sender, _) = broadcast::channel(FRAMES_KEPT);
        let stop = Arc::new(AtomicBool::new(false));
        let (frames, stopped) = (sender.clone(), Arc::clone(&stop));
        let joints = settings.joints.clone();
        // The reader's ports stay on its thread.
        let thread = std::thread::Builder::new()
            .name("console-stream".into())
            .spawn(move || Reader::new(client, frames, joints).run(&stopped))
            .map_err(|source| ConsoleError::Runtime { source })?;
        Ok(Frames {
            sender,
            stop,
            thread: Some(thread),
        })
    }

    /// A new receiver of the frames from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.sender.subscribe()
    }
}

impl Drop for Frames {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The daemon's streams as the thread holds them while the daemon is there.
struct Subscriptions {
    status: StatusStream,
    tracking: Tracking,
}

/// The stream thread's state.
struct Reader {
    client: Client,
    sender: broadcast::Sender<Arc<str>>,
    subscriptions: Option<Subscriptions>,
    decimator: Decimator,
    status: Option<DaemonStatus>,
    status_changed: Instant,
    skills: Vec<SkillInfo>,
    slow_due: Instant,
    error: Option<String>,
    joints: Vec<String>,
}

impl Reader {
    fn new(client: Client, sender: broadcast::Sender<Arc<str>>, joints: Vec<String>) -> Reader {
        let now = Instant::now();
        Reader {
            client,
            sender,
            joints,
            subscriptions: None,
            decimator: Decimator::default(),
            status: None,
            status_changed: now,
            skills: Vec::new(),
            slow_due: now,
            error: None,
        }
    }

    fn run(mut self, stop: &AtomicBool) {
        let mut next = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if let Err(error) = self.read() {
                self.error = Some(error.to_string());
                self.subscriptions = None;
            }
            if self.sender.receiver_count() > 0 {
                let frame: Arc<str> = Arc::from(self.frame().to_string());
                let _ = self.sender.send(frame);
            }
            next += FRAME_PERIOD;
            let now = Instant::now();
            match next.checked_duration_since(now) {
                Some(wait) => std::thread::sleep(wait),
                None => next = now,
            }
        }
    }

    /// Reads what arrived; opens the daemon's streams when it (re)appears.
    fn read(&mut self) -> Result<(), ClientError> {
        let now = Instant::now();
        let slow = now >= self.slow_due;
        if slow {
            self.slow_due = now + SLOW_PERIOD;
        }
        if self.subscriptions.is_none() {
            if !slow {
                return Ok(());
            }
            self.subscriptions = Some(Subscriptions {
                status: self.client.status_stream()?,
                tracking: self.client.tracking()?,
            });
            self.status_changed = now;
        }
        let Some(subscriptions) = self.subscriptions.as_mut() else {
            return Ok(());
        };
        while let Some(sample) = subscriptions.tracking.receive()? {
            // An invalid sample is not plotted; the stream goes on.
            if let Ok(sample) = sample {
                self.decimator.offer(&sample);
            }
        }
        if let Some(status) = subscriptions.status.newest()? {
            if self.status.is_none_or(|old| old.seq != status.seq) {
                self.status_changed = now;
            }
            self.status = Some(status);
        }
        if now.duration_since(self.status_changed) > DAEMON_SILENCE {
            // Let go of its services, so that a daemon starting again can create them anew.
            self.subscriptions = None;
            self.status = None;
            self.error = Some("the daemon publishes no status (is it running?)".into());
            return Ok(());
        }
        if slow {
            self.skills = self.client.skills()?;
        }
        self.error = None;
        Ok(())
    }

    fn frame(&mut self) -> serde_json::Value {
        let alive = self.subscriptions.is_some() && self.status.is_some();
        serde_json::json!({
            "daemon": alive,
            "reason": self.error,
            "status": self.status.filter(|_| alive).map(|s| status_json(&s, &self.skills)),
            "tracking": self.decimator.take(),
            "lost": self.decimator.lost(),
            "joints": self.joints,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64) -> TrackingSample {
        let mut s = TrackingSample {
            seq,
            sim_time_ns: seq * 1_000_000,
            count: 4,
            ..TrackingSample::default()
        };
        s.q[0] = seq as f64;
        s.q_des[3] = -(seq as f64);
        s
    }

    #[test]
    fn one_sample_per_plot_period_reaches_the_page_at_least_thirty_times_a_second() {
        let mut decimator = Decimator::default();
        let per_frame = FRAME_PERIOD.as_millis() as u64;
        let mut frames = Vec::new();
        // One second of samples at 1 kHz, read once per frame.
        for frame in 0..(1000 / per_frame) {
            for seq in frame * per_frame..(frame + 1) * per_frame {
                decimator.offer(&sample(seq));
            }
            frames.push(decimator.take());
        }
        assert!(frames.len() >= 30, "{} frames a second", frames.len());
        assert!(
            frames.iter().all(|f| !f.is_empty()),
            "a frame without samples"
        );
        let all: Vec<PlotSample> = frames.into_iter().flatten().collect();
        assert_eq!(all.len() as u64, 1_000_000_000 / TRACE_PERIOD_NS);
        for (k, s) in all.iter().enumerate() {
            let seq = k as u64 * (TRACE_PERIOD_NS / 1_000_000);
            assert!((s.t - seq as f64 * 1e-3).abs() < 1e-12, "{} at {k}", s.t);
            assert_eq!((s.q.len(), s.q_des.len()), (4, 4));
            assert_eq!((s.q[0], s.q_des[3]), (seq as f64, -(seq as f64)));
        }
        assert_eq!(decimator.lost(), 0);
    }

    #[test]
    fn gaps_are_counted_a_backlog_is_cut_and_a_new_plant_starts_over() {
        let mut decimator = Decimator::default();
        decimator.offer(&sample(0));
        decimator.offer(&sample(5));
        decimator.offer(&sample(9));
        assert_eq!(decimator.lost(), 4 + 3);
        decimator.take();
        // Ten seconds unread: only the newest MAX_PER_FRAME go out.
        for seq in 10..10_010 {
            decimator.offer(&sample(seq));
        }
        let backlog = decimator.take();
        assert_eq!(backlog.len(), MAX_PER_FRAME);
        let newest = backlog.last().map_or(0.0, |s| s.t);
        assert!((newest - 10.0).abs() < 1e-12, "{newest}");
        // Time back at zero: taken at once.
        decimator.offer(&TrackingSample {
            seq: 10_010,
            count: 4,
            ..TrackingSample::default()
        });
        assert_eq!(decimator.take().len(), 1);
    }
}
