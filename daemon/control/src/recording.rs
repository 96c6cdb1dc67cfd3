//! The teach recording: a buffer of fixed capacity, allocated once, filled by the control loop at
//! its rate and handed whole to the request thread when teaching stops.

use shared_types::MAX_JOINTS;

/// One demonstration being recorded: times (s, from the start of teaching) and joint angles.
#[derive(Debug)]
pub struct Recording {
    t: Vec<f64>,
    q: Vec<[f64; MAX_JOINTS]>,
    capacity: usize,
    count: usize,
}

impl Recording {
    /// An empty recording that can hold `capacity` samples (allocates now, never later).
    pub fn with_capacity(capacity: usize) -> Recording {
        Recording {
            t: Vec::with_capacity(capacity),
            q: Vec::with_capacity(capacity),
            capacity,
            count: 0,
        }
    }

    /// Forgets every sample, keeping the memory.
    pub fn clear(&mut self, joints: usize) {
        self.t.clear();
        self.q.clear();
        self.count = joints.min(MAX_JOINTS);
    }

    /// Appends one sample of the first `count` joints (given to [`Recording::clear`]); returns
    /// false, storing nothing, when the buffer is full (it never grows).
    pub fn push(&mut self, t: f64, q: &[f64; MAX_JOINTS]) -> bool {
        if self.t.len() >= self.capacity {
            return false;
        }
        self.t.push(t);
        self.q.push(*q);
        true
    }

    /// Number of samples recorded.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// No sample recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Whether another sample would be refused.
    pub fn is_full(&self) -> bool {
        self.t.len() >= self.capacity
    }

    /// Number of joints per sample.
    pub fn joints(&self) -> usize {
        self.count
    }

    /// The recorded times, s.
    pub fn times(&self) -> &[f64] {
        &self.t
    }

    /// The recorded angles, one slice of [`Recording::joints`] values per sample.
    pub fn joint_angles(&self) -> impl Iterator<Item = &[f64]> {
        self.q.iter().map(|q| &q[..self.count])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_recording_refuses_samples_and_never_grows() {
        let mut recording = Recording::with_capacity(3);
        recording.clear(2);
        let sample = [1.0; MAX_JOINTS];
        assert!(recording.push(0.0, &sample));
        assert!(recording.push(0.001, &sample));
        assert!(recording.push(0.002, &sample));
        assert!(recording.is_full());
        assert!(!recording.push(0.003, &sample));
        assert_eq!(recording.len(), 3);
        assert_eq!(recording.times(), &[0.0, 0.001, 0.002]);
        assert!(recording.joint_angles().all(|q| q == [1.0, 1.0]));
        recording.clear(2);
        assert!(recording.is_empty());
        assert!(recording.t.capacity() >= 3);
    }
}
