//! The `demos` request-response service: lossless upload of a demonstration in chunks.
//!
//! # Protocol
//! An upload is a sequence of [`DemoChunk`]s with the same `upload_id` (chosen by the client, for
//! example from its pid and a counter), `chunk_index` 0, 1, 2, .. and `last = 1` on the final one.
//! Every chunk repeats the upload's header (`skill`, `count`, `joint_names`, `total_samples`).
//! The server answers each chunk with a [`DemoAck`]; a client sends the next chunk after the ack
//! of the previous one (stop and wait), so nothing is lost to a full buffer.
//!
//! # Checksum
//! `DemoChunk::checksum` is FNV-1a 64 (offset basis `0xcbf29ce484222325`, prime `0x100000001b3`)
//! over the samples of the upload from its first sample up to the last sample of this chunk,
//! cumulatively: for each sample in order, the 8 little-endian bytes of `t`, then the 8
//! little-endian bytes of each of the `count` joint angles `q[0..count]`. Every chunk can thus be
//! checked on arrival, and the last chunk's checksum covers the whole upload. The server commits
//! the demonstration only when the last chunk arrives in order, with the right checksum and with
//! exactly `total_samples` samples received; otherwise nothing of it becomes visible.
//! [`UploadTracker`] implements these rules for the server.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::codes::ResponseCode;
use crate::text::{
    read_joint_name, read_skill_name, read_text, skill_name, write_text, write_text_truncated,
};
use crate::validate::{Validate, ValidationError, finite, flag, in_range, joint_count};
use crate::{
    DEMO_CHUNK_SAMPLES, JOINT_NAME_CAP, MAX_DEMO_SAMPLES, MAX_JOINTS, REASON_CAP, SKILL_NAME_CAP,
};

/// One chunk of a demonstration upload (client -> daemon).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("exoteach::DemoChunk")
)]
#[repr(C)]
pub struct DemoChunk {
    /// The client's message counter.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when written, ns.
    pub stamp_ns: u64,
    /// Identifies the upload; the same in all its chunks.
    pub upload_id: u64,
    /// Cumulative FNV-1a 64 of the upload's samples up to this chunk (see the module docs).
    pub checksum: u64,
    /// 0, 1, 2, .. within the upload.
    pub chunk_index: u32,
    /// 1 on the upload's final chunk, else 0.
    pub last: u32,
    /// The number of samples of the whole upload (1..=MAX_DEMO_SAMPLES).
    pub total_samples: u32,
    /// The number of samples in this chunk (1..=DEMO_CHUNK_SAMPLES).
    pub n_samples: u32,
    /// The number of joints (1..=MAX_JOINTS).
    pub count: u32,
    /// Padding (write 0).
    pub pad0: u32,
    /// The skill this demonstration teaches.
    pub skill: [u8; SKILL_NAME_CAP],
    /// The joints' names, `count` of them, in the column order of `q`; the rest all zero.
    pub joint_names: [[u8; JOINT_NAME_CAP]; MAX_JOINTS],
    /// Time of each sample, s, strictly increasing (also across chunks).
    pub t: [f64; DEMO_CHUNK_SAMPLES],
    /// Joint angles of each sample, rad: `q[sample][joint]`.
    pub q: [[f64; MAX_JOINTS]; DEMO_CHUNK_SAMPLES],
}

impl DemoChunk {
    /// The skill name (after `validate`, never fails).
    pub fn skill_name(&self) -> Result<&str, ValidationError> {
        read_skill_name(&self.skill, "skill")
    }

    /// The name of joint `index` (after `validate`, never fails for `index < count`).
    pub fn joint_name(&self, index: usize) -> Result<&str, ValidationError> {
        match self.joint_names.get(index) {
            Some(bytes) => read_joint_name(bytes, "joint_names", index),
            None => Err(ValidationError::OutOfRange {
                field: "joint_names",
                value: index as u64,
                min: 0,
                max: MAX_JOINTS as u64 - 1,
            }),
        }
    }

    /// Whether another chunk has the same upload header (skill, joints, total).
    pub fn same_header(&self, other: &DemoChunk) -> bool {
        self.upload_id == other.upload_id
            && self.total_samples == other.total_samples
            && self.count == other.count
            && self.skill == other.skill
            && self.joint_names == other.joint_names
    }

    /// Splits a demonstration into chunks (`q[i]` holds the joint angles of sample `i`), with
    /// stamps and sequence numbers left for the sender to fill in.
    pub fn split(
        upload_id: u64,
        skill: &str,
        joints: &[&str],
        t: &[f64],
        q: &[&[f64]],
    ) -> Result<Vec<DemoChunk>, ValidationError> {
        let count = joint_count(joints.len() as u32, "count")?;
        let total = in_range(
            t.len() as u64,
            1,
            u64::from(MAX_DEMO_SAMPLES),
            "total_samples",
        )? as u32;
        if q.len() != t.len() {
            return Err(ValidationError::Inconsistent {
                field: "q",
                rule: "must have one row per time sample",
            });
        }
        let mut header = DemoChunk::zeroed();
        header.upload_id = upload_id;
        header.total_samples = total;
        header.count = count as u32;
        header.skill = skill_name(skill, "skill")?;
        for (i, name) in joints.iter().enumerate() {
            crate::text::check_joint_name(name, JOINT_NAME_CAP, "joint_names", i)?;
            header.joint_names[i] = write_text(name, "joint_names")?;
        }
        let mut hash = Fnv1a64::new();
        let n_chunks = t.len().div_ceil(DEMO_CHUNK_SAMPLES);
        let mut chunks = Vec::with_capacity(n_chunks);
        for (index, (t_part, q_part)) in t
            .chunks(DEMO_CHUNK_SAMPLES)
            .zip(q.chunks(DEMO_CHUNK_SAMPLES))
            .enumerate()
        {
            let mut chunk = header;
            chunk.chunk_index = index as u32;
            chunk.last = u32::from(index + 1 == n_chunks);
            chunk.n_samples = t_part.len() as u32;
            for (s, (&ts, row)) in t_part.iter().zip(q_part).enumerate() {
                if row.len() != count {
                    return Err(ValidationError::Inconsistent {
                        field: "q",
                        rule: "every row must have one angle per joint",
                    });
                }
                chunk.t[s] = ts;
                chunk.q[s][..count].copy_from_slice(row);
                hash.sample(ts, row);
            }
            chunk.checksum = hash.value();
            chunk.validate()?;
            chunks.push(chunk);
        }
        Ok(chunks)
    }

    /// A chunk with every field zero (not valid as it is).
    pub fn zeroed() -> Self {
        DemoChunk {
            seq: 0,
            stamp_ns: 0,
            upload_id: 0,
            checksum: 0,
            chunk_index: 0,
            last: 0,
            total_samples: 0,
            n_samples: 0,
            count: 0,
            pad0: 0,
            skill: [0; SKILL_NAME_CAP],
            joint_names: [[0; JOINT_NAME_CAP]; MAX_JOINTS],
            t: [0.0; DEMO_CHUNK_SAMPLES],
            q: [[0.0; MAX_JOINTS]; DEMO_CHUNK_SAMPLES],
        }
    }
}

impl Validate for DemoChunk {
    /// Checks the chunk on its own: counts, flags, names, finite and strictly increasing times,
    /// finite angles. The checksum and the order across chunks need the upload's history:
    /// [`UploadTracker`].
    fn validate(&self) -> Result<(), ValidationError> {
        let count = joint_count(self.count, "count")?;
        let total = in_range(
            u64::from(self.total_samples),
            1,
            u64::from(MAX_DEMO_SAMPLES),
            "total_samples",
        )?;
        let n = in_range(
            u64::from(self.n_samples),
            1,
            DEMO_CHUNK_SAMPLES as u64,
            "n_samples",
        )? as usize;
        let max_chunks = total.div_ceil(DEMO_CHUNK_SAMPLES as u64);
        in_range(
            u64::from(self.chunk_index),
            0,
            max_chunks - 1,
            "chunk_index",
        )?;
        flag(self.last, "last")?;
        self.skill_name()?;
        for i in 0..count {
            self.joint_name(i)?;
        }
        if let Some(i) = (count..MAX_JOINTS).find(|&i| self.joint_names[i].iter().any(|&b| b != 0))
        {
            return Err(ValidationError::BadName {
                field: "joint_names",
                index: i,
                rule: "names beyond count must be empty",
            });
        }
        for i in 0..count {
            if (0..i).any(|j| self.joint_names[j] == self.joint_names[i]) {
                return Err(ValidationError::BadName {
                    field: "joint_names",
                    index: i,
                    rule: "joint names must be unique",
                });
            }
        }
        finite(&self.t[..n], "t")?;
        if let Some(i) = (1..n).find(|&i| self.t[i] <= self.t[i - 1]) {
            return Err(ValidationError::BadValue {
                field: "t",
                index: i,
                rule: "times must increase strictly",
            });
        }
        for (s, row) in self.q[..n].iter().enumerate() {
            if let Some(j) = row[..count].iter().position(|v| !v.is_finite()) {
                return Err(ValidationError::NonFinite {
                    field: "q",
                    index: s * MAX_JOINTS + j,
                });
            }
        }
        Ok(())
    }
}

/// The daemon's answer to a [`DemoChunk`] (daemon -> client).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("exoteach::DemoAck"))]
#[repr(C)]
pub struct DemoAck {
    /// The daemon's message counter.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when written, ns.
    pub stamp_ns: u64,
    /// The upload answered.
    pub upload_id: u64,
    /// The chunk answered.
    pub chunk_index: u32,
    /// A [`ResponseCode`]: `Ok` for a chunk accepted (and, on the last chunk, the demonstration
    /// committed); anything else aborts the upload (nothing of it is stored).
    pub code: u32,
    /// Samples of the upload accepted so far.
    pub samples_received: u32,
    /// Padding (write 0).
    pub pad0: u32,
    /// Why (for anything but `Ok`; on the committed last chunk, for example the stored file).
    pub reason: [u8; REASON_CAP],
}

impl DemoAck {
    /// An acknowledgement; `reason` is truncated to fit.
    pub fn new(chunk: &DemoChunk, code: ResponseCode, samples_received: u32, reason: &str) -> Self {
        DemoAck {
            seq: 0,
            stamp_ns: 0,
            upload_id: chunk.upload_id,
            chunk_index: chunk.chunk_index,
            code: code.as_u32(),
            samples_received,
            pad0: 0,
            reason: write_text_truncated(reason),
        }
    }

    /// The decoded code (after `validate`, never fails).
    pub fn response_code(&self) -> Result<ResponseCode, ValidationError> {
        ResponseCode::decode(self.code, "code")
    }

    /// The reason text (after `validate`, never fails).
    pub fn reason_text(&self) -> Result<&str, ValidationError> {
        read_text(&self.reason, "reason", 0)
    }
}

impl Validate for DemoAck {
    fn validate(&self) -> Result<(), ValidationError> {
        self.response_code()?;
        self.reason_text()?;
        in_range(
            u64::from(self.samples_received),
            0,
            u64::from(MAX_DEMO_SAMPLES),
            "samples_received",
        )?;
        Ok(())
    }
}

/// FNV-1a 64, fed sample by sample as the demonstration checksum defines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fnv1a64(u64);

impl Default for Fnv1a64 {
    fn default() -> Self {
        Self::new()
    }
}

impl Fnv1a64 {
    const OFFSET_BASIS: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    /// The empty hash (the offset basis).
    pub const fn new() -> Self {
        Fnv1a64(Self::OFFSET_BASIS)
    }

    /// Feeds bytes.
    pub fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(Self::PRIME);
        }
    }

    /// Feeds one sample: `t` then each angle, as little-endian IEEE 754 bytes.
    pub fn sample(&mut self, t: f64, q: &[f64]) {
        self.bytes(&t.to_le_bytes());
        for v in q {
            self.bytes(&v.to_le_bytes());
        }
    }

    /// The hash so far.
    pub const fn value(&self) -> u64 {
        self.0
    }
}

/// Why an upload was aborted: the code and reason for the [`DemoAck`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UploadRejection {
    /// The code to answer with.
    pub code: ResponseCode,
    /// The reason to answer with.
    pub reason: &'static str,
}

/// The server's side of one upload: checks order, header, time continuity, checksum and the
/// final sample count. The caller stores the accepted chunks' samples aside and commits them only
/// when [`UploadTracker::accept`] returns `Ok(true)` (the last chunk is good).
#[derive(Debug, Clone)]
pub struct UploadTracker {
    header: DemoChunk,
    next_index: u32,
    received: u32,
    last_t: f64,
    hash: Fnv1a64,
}

impl UploadTracker {
    /// Starts tracking with the upload's first chunk (which must have index 0); the chunk is
    /// accepted as by `accept`. Returns the tracker and whether the upload is complete.
    pub fn start(first: &DemoChunk) -> Result<(UploadTracker, bool), UploadRejection> {
        if first.chunk_index != 0 {
            return Err(UploadRejection {
                code: ResponseCode::OutOfOrder,
                reason: "an upload must start with chunk 0",
            });
        }
        let mut tracker = UploadTracker {
            header: *first,
            next_index: 0,
            received: 0,
            last_t: f64::NEG_INFINITY,
            hash: Fnv1a64::new(),
        };
        let done = tracker.accept(first)?;
        Ok((tracker, done))
    }

    /// Checks the next chunk (already `validate`d by the caller or not: it is validated again).
    /// `Ok(true)`: it was the last chunk and the whole upload is correct: commit it now.
    /// `Ok(false)`: accepted, more chunks to come. `Err`: abort the upload, discard its samples.
    pub fn accept(&mut self, chunk: &DemoChunk) -> Result<bool, UploadRejection> {
        if chunk.validate().is_err() {
            return Err(UploadRejection {
                code: ResponseCode::InvalidRequest,
                reason: "the chunk breaks a field rule",
            });
        }
        if !chunk.same_header(&self.header) {
            return Err(UploadRejection {
                code: ResponseCode::InvalidRequest,
                reason: "the chunk's header differs from the upload's first chunk",
            });
        }
        if chunk.chunk_index != self.next_index {
            return Err(UploadRejection {
                code: ResponseCode::OutOfOrder,
                reason: "the chunk is not the next one of its upload",
            });
        }
        let n = chunk.n_samples as usize;
        let count = chunk.count as usize;
        if chunk.t[0] <= self.last_t {
            return Err(UploadRejection {
                code: ResponseCode::InvalidRequest,
                reason: "times must increase strictly across chunks",
            });
        }
        let received = u64::from(self.received) + n as u64;
        if received > u64::from(chunk.total_samples) {
            return Err(UploadRejection {
                code: ResponseCode::CountMismatch,
                reason: "more samples than total_samples",
            });
        }
        let mut hash = self.hash;
        for s in 0..n {
            hash.sample(chunk.t[s], &chunk.q[s][..count]);
        }
        if hash.value() != chunk.checksum {
            return Err(UploadRejection {
                code: ResponseCode::ChecksumMismatch,
                reason: "the cumulative checksum does not match the samples",
            });
        }
        let last = chunk.last == 1;
        if last && received != u64::from(chunk.total_samples) {
            return Err(UploadRejection {
                code: ResponseCode::CountMismatch,
                reason: "the last chunk arrived before total_samples samples",
            });
        }
        if !last && received == u64::from(chunk.total_samples) {
            return Err(UploadRejection {
                code: ResponseCode::CountMismatch,
                reason: "total_samples reached but the chunk is not marked last",
            });
        }
        self.hash = hash;
        self.received = received as u32;
        self.last_t = chunk.t[n - 1];
        self.next_index += 1;
        Ok(last)
    }

    /// Samples accepted so far.
    pub fn received(&self) -> u32 {
        self.received
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FNV-1a 64 test vectors from the reference (Fowler, Noll, Vo): "" and "a" and "foobar".
    #[test]
    fn fnv1a64_matches_reference_vectors() {
        let h = |s: &str| {
            let mut f = Fnv1a64::new();
            f.bytes(s.as_bytes());
            f.value()
        };
        assert_eq!(h(""), 0xcbf29ce484222325);
        assert_eq!(h("a"), 0xaf63dc4c8601ec8c);
        assert_eq!(h("foobar"), 0x85944171f73967e8);
    }

    fn demo(n: usize) -> (Vec<f64>, Vec<[f64; 2]>) {
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let q = t.iter().map(|&t| [t.sin(), 0.5 * t]).collect();
        (t, q)
    }

    fn split(n: usize) -> Vec<DemoChunk> {
        let (t, q) = demo(n);
        let rows: Vec<&[f64]> = q.iter().map(|r| &r[..]).collect();
        DemoChunk::split(42, "reach", &["shoulder", "elbow"], &t, &rows).unwrap()
    }

    #[test]
    fn split_covers_every_sample_and_the_last_checksum_covers_the_upload() {
        let n = 2 * DEMO_CHUNK_SAMPLES + 5;
        let chunks = split(n);
        assert_eq!(chunks.len(), 3);
        assert_eq!(
            chunks.iter().map(|c| c.n_samples as usize).sum::<usize>(),
            n
        );
        assert_eq!(chunks.iter().filter(|c| c.last == 1).count(), 1);
        assert_eq!(chunks[2].last, 1);
        // Independent: hash the little-endian bytes of the whole demonstration in one pass.
        let (t, q) = demo(n);
        let mut bytes = Vec::new();
        for (ts, row) in t.iter().zip(&q) {
            bytes.extend_from_slice(&ts.to_le_bytes());
            bytes.extend_from_slice(&row[0].to_le_bytes());
            bytes.extend_from_slice(&row[1].to_le_bytes());
        }
        let mut whole = Fnv1a64::new();
        whole.bytes(&bytes);
        assert_eq!(chunks[2].checksum, whole.value());
        assert_eq!(chunks[1].joint_name(1), Ok("elbow"));
    }

    #[test]
    fn tracker_commits_only_a_complete_correct_upload() {
        let chunks = split(2 * DEMO_CHUNK_SAMPLES + 5);
        let (mut tr, done) = UploadTracker::start(&chunks[0]).unwrap();
        assert!(!done);
        assert_eq!(tr.accept(&chunks[1]), Ok(false));
        assert_eq!(tr.accept(&chunks[2]), Ok(true));
        assert_eq!(tr.received() as usize, 2 * DEMO_CHUNK_SAMPLES + 5);

        // Out of order, duplicated, corrupted, or truncated uploads are refused.
        let (mut tr, _) = UploadTracker::start(&chunks[0]).unwrap();
        assert_eq!(
            tr.accept(&chunks[2]).unwrap_err().code,
            ResponseCode::OutOfOrder
        );
        assert_eq!(
            tr.accept(&chunks[0]).unwrap_err().code,
            ResponseCode::OutOfOrder
        );
        let mut corrupt = chunks[1];
        corrupt.q[3][1] += 1e-12;
        assert_eq!(
            tr.accept(&corrupt).unwrap_err().code,
            ResponseCode::ChecksumMismatch
        );
        let mut early_last = chunks[1];
        early_last.last = 1;
        assert_eq!(
            tr.accept(&early_last).unwrap_err().code,
            ResponseCode::CountMismatch
        );
        let mut other = chunks[1];
        other.skill[0] = b'x';
        assert_eq!(
            tr.accept(&other).unwrap_err().code,
            ResponseCode::InvalidRequest
        );
        assert!(UploadTracker::start(&chunks[1]).is_err());
    }

    #[test]
    fn chunk_validation_names_the_field() {
        let good = split(10)[0];
        assert!(good.validate().is_ok());
        let check = |f: &dyn Fn(&mut DemoChunk), field: &str| {
            let mut c = good;
            f(&mut c);
            let err = c.validate().unwrap_err();
            assert!(err.to_string().contains(&format!("`{field}")), "{err}");
        };
        check(&|c| c.count = 0, "count");
        check(&|c| c.n_samples = 0, "n_samples");
        check(
            &|c| c.n_samples = DEMO_CHUNK_SAMPLES as u32 + 1,
            "n_samples",
        );
        check(&|c| c.total_samples = 0, "total_samples");
        check(&|c| c.chunk_index = 1, "chunk_index");
        check(&|c| c.last = 2, "last");
        check(&|c| c.t[3] = c.t[2], "t[3");
        check(&|c| c.t[0] = f64::NAN, "t[0");
        check(&|c| c.q[1][1] = f64::INFINITY, "q[9");
        check(&|c| c.joint_names[1] = c.joint_names[0], "joint_names[1");
        check(&|c| c.joint_names[5][0] = b'x', "joint_names[5");
        check(&|c| c.joint_names[0][0] = b',', "joint_names[0");
        check(&|c| c.skill = [0; SKILL_NAME_CAP], "skill");
    }

    #[test]
    fn acks_validate() {
        let chunk = split(3)[0];
        let ack = DemoAck::new(&chunk, ResponseCode::ChecksumMismatch, 0, "bad");
        assert!(ack.validate().is_ok());
        assert_eq!(ack.reason_text(), Ok("bad"));
        let mut bad = ack;
        bad.code = 0;
        assert!(bad.validate().is_err());
    }
}
