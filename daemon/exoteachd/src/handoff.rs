//! Hand-offs between the control loop and the other threads: bounded, preallocated queues whose
//! two ends never block.
//!
//! Both ends are `std::sync::mpsc::sync_channel` halves restricted to `try_send`/`try_recv`. The
//! bounded channel is a preallocated array of slots driven by atomics (no allocation per message);
//! its only mutex guards the list of *blocked* waiters and is taken only when a waiter is
//! registered, which never happens because neither half here exposes a blocking call. So the loop
//! takes no lock and allocates nothing when it sends or receives.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

/// The sending end: [`Outbox::offer`] never blocks.
#[derive(Debug)]
pub struct Outbox<T>(SyncSender<T>);

/// The receiving end: [`Inbox::take`] never blocks.
#[derive(Debug)]
pub struct Inbox<T>(Receiver<T>);

/// A queue of at most `capacity` items, preallocated now.
pub fn queue<T>(capacity: usize) -> (Outbox<T>, Inbox<T>) {
    let (sender, receiver) = sync_channel(capacity.max(1));
    (Outbox(sender), Inbox(receiver))
}

impl<T> Outbox<T> {
    /// Queues `item`, or gives it back when the queue is full or the other end is gone.
    pub fn offer(&self, item: T) -> Result<(), T> {
        self.0.try_send(item).map_err(|error| match error {
            TrySendError::Full(item) | TrySendError::Disconnected(item) => item,
        })
    }
}

impl<T> Inbox<T> {
    /// The oldest queued item, if any.
    pub fn take(&self) -> Option<T> {
        // Empty or disconnected: nothing to take either way.
        self.0.try_recv().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_arrive_in_order_and_a_full_queue_gives_the_item_back() {
        let (outbox, inbox) = queue(2);
        assert_eq!(outbox.offer(1), Ok(()));
        assert_eq!(outbox.offer(2), Ok(()));
        assert_eq!(outbox.offer(3), Err(3));
        assert_eq!(inbox.take(), Some(1));
        assert_eq!(outbox.offer(3), Ok(()));
        assert_eq!(inbox.take(), Some(2));
        assert_eq!(inbox.take(), Some(3));
        assert_eq!(inbox.take(), None);
        drop(inbox);
        assert_eq!(outbox.offer(4), Err(4));
    }
}
