//! Demonstration uploads over `demos`: chunks, stop and wait, nothing stored unless all arrive.

use shared_types::time::monotonic_ns;
use shared_types::{DemoChunk, ResponseCode};

use super::client::wait;
use super::error::invalid_answer;
use super::exchange::{Demos, Exchange};
use super::{Client, ClientError};

/// A demonstration to upload: its joints, the time of each sample and one row of angles per
/// sample (`q[sample][joint]`, rad, in the order of `joints`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Demonstration {
    /// The joints' names, the robot's in its order.
    pub joints: Vec<String>,
    /// Sample times, s, strictly increasing.
    pub t: Vec<f64>,
    /// Joint angles, one row per sample.
    pub q: Vec<Vec<f64>>,
}

impl Demonstration {
    /// The demonstration of `joints` sampled at `t`, from one column of angles per joint.
    pub fn from_columns(joints: &[String], t: &[f64], columns: &[&[f64]]) -> Demonstration {
        Demonstration {
            joints: joints.to_vec(),
            t: t.to_vec(),
            q: (0..t.len())
                .map(|l| columns.iter().map(|column| column[l]).collect())
                .collect(),
        }
    }
}

impl Client {
    /// Uploads `demo` as a demonstration of `skill`; returns the daemon's last word (where it
    /// stored it). Any refused chunk aborts the upload and nothing of it is stored.
    pub fn upload(&mut self, skill: &str, demo: &Demonstration) -> Result<String, ClientError> {
        let joints: Vec<&str> = demo.joints.iter().map(String::as_str).collect();
        let rows: Vec<&[f64]> = demo.q.iter().map(Vec::as_slice).collect();
        let upload_id = self.next_upload_id();
        let chunks = DemoChunk::split(upload_id, skill, &joints, &demo.t, &rows)
            .map_err(ClientError::Invalid)?;
        let port = self.demos_port()?;
        let mut reason = String::new();
        for (seq, mut chunk) in chunks.into_iter().enumerate() {
            chunk.seq = seq as u64;
            chunk.stamp_ns = monotonic_ns();
            let mut exchange = Exchange::<Demos>::start(&port, chunk)?;
            let ack = wait(self.settings(), self.timeout(), "answer", || {
                exchange.poll()
            })?;
            let code = ack.response_code().map_err(invalid_answer("upload ack"))?;
            ack.reason_text().unwrap_or("").clone_into(&mut reason);
            if code != ResponseCode::Ok {
                return Err(ClientError::UploadRefused { code, reason });
            }
        }
        Ok(reason)
    }
}
