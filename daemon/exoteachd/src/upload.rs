//! The server side of demonstration uploads over `demos`: chunks are checked as they arrive (the
//! wire's [`UploadTracker`]: order, header, cumulative checksum, sample count) and kept aside; the
//! demonstration is validated against the robot and committed only when its last chunk is good.
//! A partial, refused or abandoned upload is never visible.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use shared_types::demo::UploadTracker;
use shared_types::{DemoChunk, ResponseCode, ValidationError};

use exoteach_learn::demo::Demo;

/// Uploads in progress at most (more are answered `Busy`).
pub const MAX_UPLOADS: usize = 8;
/// An upload that receives no chunk for this long is dropped.
pub const UPLOAD_IDLE: Duration = Duration::from_secs(30);

/// What became of a chunk.
#[derive(Debug)]
pub enum ChunkOutcome {
    /// Accepted; more chunks to come.
    Accepted {
        /// Samples received so far.
        received: u32,
    },
    /// The last chunk: the whole demonstration is valid, to be stored now.
    Complete {
        /// The skill.
        skill: String,
        /// The demonstration.
        demo: Demo,
        /// Samples received.
        received: u32,
    },
    /// Refused; the upload (if any) is dropped.
    Refused {
        /// The code for the ack.
        code: ResponseCode,
        /// Why.
        reason: String,
    },
}

struct Upload {
    tracker: UploadTracker,
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    last_chunk: Instant,
}

/// The uploads in progress.
pub struct Uploads {
    joints: Vec<String>,
    active: BTreeMap<u64, Upload>,
}

fn refused(code: ResponseCode, reason: impl Into<String>) -> ChunkOutcome {
    ChunkOutcome::Refused {
        code,
        reason: reason.into(),
    }
}

impl Uploads {
    /// No upload yet, for a robot with these joints.
    pub fn new(joints: &[String]) -> Uploads {
        Uploads {
            joints: joints.to_vec(),
            active: BTreeMap::new(),
        }
    }

    /// Number of uploads in progress.
    pub fn len(&self) -> usize {
        self.active.len()
    }

    /// No upload in progress.
    pub fn is_empty(&self) -> bool {
        self.active.is_empty()
    }

    /// Abandons an upload; whether it existed.
    pub fn cancel(&mut self, upload_id: u64) -> bool {
        self.active.remove(&upload_id).is_some()
    }

    /// Drops uploads idle for longer than [`UPLOAD_IDLE`].
    pub fn expire(&mut self, now: Instant) {
        self.active
            .retain(|_, upload| now.duration_since(upload.last_chunk) < UPLOAD_IDLE);
    }

    /// Handles one received chunk: `checked` is the chunk after field validation, `raw` as
    /// received (for its upload id when it is invalid).
    pub fn accept(
        &mut self,
        checked: Result<DemoChunk, ValidationError>,
        raw: &DemoChunk,
    ) -> ChunkOutcome {
        let chunk = match checked {
            Ok(chunk) => chunk,
            Err(error) => {
                self.active.remove(&raw.upload_id);
                return refused(ResponseCode::InvalidRequest, error.to_string());
            }
        };
        let id = chunk.upload_id;
        let outcome = self.accept_valid(&chunk);
        match &outcome {
            ChunkOutcome::Accepted { .. } => {}
            ChunkOutcome::Complete { .. } | ChunkOutcome::Refused { .. } => {
                self.active.remove(&id);
            }
        }
        outcome
    }

    fn accept_valid(&mut self, chunk: &DemoChunk) -> ChunkOutcome {
        let count = chunk.count as usize;
        let mut names = Vec::with_capacity(count);
        for i in 0..count {
            match chunk.joint_name(i) {
                Ok(name) => names.push(name.to_owned()),
                Err(error) => return refused(ResponseCode::InvalidRequest, error.to_string()),
            }
        }
        if names != self.joints {
            return refused(
                ResponseCode::Refused,
                format!(
                    "joints {names:?} are not the robot's {:?} (names and order must match)",
                    self.joints
                ),
            );
        }
        let n = chunk.n_samples as usize;
        let done = match self.active.get_mut(&chunk.upload_id) {
            Some(upload) => match upload.tracker.accept(chunk) {
                Ok(done) => done,
                Err(rejection) => return refused(rejection.code, rejection.reason),
            },
            None => {
                if self.active.len() >= MAX_UPLOADS {
                    return refused(
                        ResponseCode::Busy,
                        format!("{MAX_UPLOADS} uploads are in progress; retry later"),
                    );
                }
                let (tracker, done) = match UploadTracker::start(chunk) {
                    Ok(started) => started,
                    Err(rejection) => return refused(rejection.code, rejection.reason),
                };
                // Memory grows with the samples received, not with the total a first chunk
                // claims: one chunk of a client cannot make the daemon reserve (and, under
                // mlockall, lock) a whole demonstration's worth.
                self.active.insert(
                    chunk.upload_id,
                    Upload {
                        tracker,
                        t: Vec::new(),
                        q: vec![Vec::new(); count],
                        last_chunk: Instant::now(),
                    },
                );
                done
            }
        };
        let Some(upload) = self.active.get_mut(&chunk.upload_id) else {
            return refused(ResponseCode::InternalError, "the upload vanished");
        };
        upload.last_chunk = Instant::now();
        upload.t.extend_from_slice(&chunk.t[..n]);
        for row in &chunk.q[..n] {
            for (column, &value) in upload.q.iter_mut().zip(row) {
                column.push(value);
            }
        }
        let received = upload.tracker.received();
        if !done {
            return ChunkOutcome::Accepted { received };
        }
        let Some(upload) = self.active.remove(&chunk.upload_id) else {
            return refused(ResponseCode::InternalError, "the upload vanished");
        };
        let skill = match chunk.skill_name() {
            Ok(skill) => skill.to_owned(),
            Err(error) => return refused(ResponseCode::InvalidRequest, error.to_string()),
        };
        let source = format!("upload {} of skill {skill}", chunk.upload_id);
        match Demo::new(source, names, upload.t, upload.q) {
            Ok(demo) => ChunkOutcome::Complete {
                skill,
                demo,
                received,
            },
            Err(error) => refused(ResponseCode::Refused, error.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joints() -> Vec<String> {
        ["a", "b"].iter().map(|s| s.to_string()).collect()
    }

    fn chunks(id: u64, names: &[&str], t: &[f64]) -> Vec<DemoChunk> {
        let rows: Vec<Vec<f64>> = t.iter().map(|&t| vec![t.sin(); names.len()]).collect();
        let refs: Vec<&[f64]> = rows.iter().map(Vec::as_slice).collect();
        DemoChunk::split(id, "wave", names, t, &refs).expect("split")
    }

    fn send(uploads: &mut Uploads, chunk: &DemoChunk) -> ChunkOutcome {
        uploads.accept(
            shared_types::Validate::validate(chunk).map(|()| *chunk),
            chunk,
        )
    }

    fn times(n: usize) -> Vec<f64> {
        (0..n).map(|i| i as f64 * 0.001).collect()
    }

    #[test]
    fn a_multi_chunk_upload_is_complete_only_at_its_last_chunk() {
        let mut uploads = Uploads::new(&joints());
        let parts = chunks(7, &["a", "b"], &times(300));
        assert_eq!(parts.len(), 3);
        for part in &parts[..2] {
            assert!(matches!(
                send(&mut uploads, part),
                ChunkOutcome::Accepted { .. }
            ));
        }
        assert_eq!(uploads.len(), 1);
        match send(&mut uploads, &parts[2]) {
            ChunkOutcome::Complete {
                skill,
                demo,
                received,
            } => {
                assert_eq!(skill, "wave");
                assert_eq!(received, 300);
                assert_eq!(demo.len(), 300);
                assert_eq!(demo.q(1)[299], (0.299f64).sin());
            }
            other => panic!("{other:?}"),
        }
        assert!(uploads.is_empty());
    }

    #[test]
    fn wrong_joints_nan_and_backwards_time_are_refused_with_reasons() {
        let mut uploads = Uploads::new(&joints());
        let wrong = chunks(1, &["a", "c"], &times(10));
        match send(&mut uploads, &wrong[0]) {
            ChunkOutcome::Refused { code, reason } => {
                assert_eq!(code, ResponseCode::Refused);
                assert!(reason.contains("not the robot's"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        let mut nan = chunks(2, &["a", "b"], &times(10))[0];
        nan.q[3][1] = f64::NAN;
        assert!(matches!(
            send(&mut uploads, &nan),
            ChunkOutcome::Refused {
                code: ResponseCode::InvalidRequest | ResponseCode::ChecksumMismatch,
                ..
            }
        ));
        let mut backwards = chunks(3, &["a", "b"], &times(10))[0];
        backwards.t[5] = backwards.t[2];
        match send(&mut uploads, &backwards) {
            ChunkOutcome::Refused { reason, .. } => {
                assert!(reason.contains("increase"), "{reason}")
            }
            other => panic!("{other:?}"),
        }
        assert!(uploads.is_empty());
    }

    #[test]
    fn a_skill_name_the_storage_refuses_is_refused_at_the_first_chunk() {
        let mut uploads = Uploads::new(&joints());
        // A client that does not check: the name is written into the chunk by hand.
        let mut first = chunks(4, &["a", "b"], &times(300))[0];
        first.skill = [0; shared_types::SKILL_NAME_CAP];
        first.skill[..2].copy_from_slice(b"-x");
        match send(&mut uploads, &first) {
            ChunkOutcome::Refused { code, reason } => {
                assert_eq!(code, ResponseCode::InvalidRequest);
                assert!(
                    reason.contains("start with a letter or a digit"),
                    "{reason}"
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(uploads.is_empty());
    }

    #[test]
    fn an_upload_without_its_last_chunk_never_completes_and_expires() {
        let mut uploads = Uploads::new(&joints());
        let parts = chunks(9, &["a", "b"], &times(300));
        send(&mut uploads, &parts[0]);
        send(&mut uploads, &parts[1]);
        assert_eq!(uploads.len(), 1);
        uploads.expire(Instant::now() + UPLOAD_IDLE + Duration::from_secs(1));
        assert!(uploads.is_empty());
        // A chunk out of order after expiry is refused, not glued to nothing.
        assert!(matches!(
            send(&mut uploads, &parts[2]),
            ChunkOutcome::Refused {
                code: ResponseCode::OutOfOrder,
                ..
            }
        ));
    }
}
