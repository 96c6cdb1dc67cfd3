//! What the daemon publishes: its status and the tracking samples of every control cycle.

use shared_types::ipc::{Checked, StatusSubscriber, TrackingSubscriber};
use shared_types::{DaemonStatus, TrackingSample};

use super::client::wait;
use super::error::invalid_answer;
use super::{Client, ClientError};

/// A subscription to the daemon's status; it remembers the newest one seen.
#[derive(Debug)]
pub struct StatusStream {
    subscriber: StatusSubscriber,
    newest: Option<DaemonStatus>,
}

impl StatusStream {
    pub(crate) fn new(subscriber: StatusSubscriber) -> Self {
        StatusStream {
            subscriber,
            newest: None,
        }
    }

    /// The newest status received so far (the service keeps the last one for a new subscriber).
    pub fn newest(&mut self) -> Result<Option<DaemonStatus>, ClientError> {
        while let Some(status) = self.subscriber.receive()? {
            let status = status.map_err(invalid_answer("status"))?;
            self.newest = Some(status);
        }
        Ok(self.newest)
    }

    /// The newest status stamped at or after `after_ns` (`CLOCK_MONOTONIC`), waiting up to
    /// `client`'s timeout for it.
    pub fn after(&mut self, client: &Client, after_ns: u64) -> Result<DaemonStatus, ClientError> {
        wait(client.settings(), client.timeout(), "status", || {
            Ok(self.newest()?.filter(|status| status.stamp_ns >= after_ns))
        })
    }
}

/// A subscription to the tracking samples. The service buffers 1024 per subscriber on the
/// realtime clock (1 s at 1 kHz), 4096 on lockstep, and drops the oldest when a reader falls
/// behind: every sample's `seq` shows the gaps.
#[derive(Debug)]
pub struct Tracking {
    subscriber: TrackingSubscriber,
}

impl Tracking {
    pub(crate) fn new(subscriber: TrackingSubscriber) -> Self {
        Tracking { subscriber }
    }

    /// The oldest sample not yet received, with the rule it broke if it is invalid.
    pub fn receive(&self) -> Result<Option<Checked<TrackingSample>>, ClientError> {
        Ok(self.subscriber.receive()?)
    }
}
