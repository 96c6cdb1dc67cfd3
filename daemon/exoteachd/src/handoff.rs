//! Hand-offs between the control loop and the other threads: bounded queues, preallocated when
//! made, whose two ends never block, never lock and never allocate (`rtrb`'s wait-free
//! single-producer single-consumer ring buffer).

use rtrb::{Consumer, Producer, RingBuffer};

/// The sending end: [`Outbox::offer`] never blocks.
#[derive(Debug)]
pub struct Outbox<T>(Producer<T>);

/// The receiving end: [`Inbox::take`] never blocks.
#[derive(Debug)]
pub struct Inbox<T>(Consumer<T>);

/// A queue of at most `capacity` items (at least one), preallocated now.
pub fn queue<T>(capacity: usize) -> (Outbox<T>, Inbox<T>) {
    let (producer, consumer) = RingBuffer::new(capacity.max(1));
    (Outbox(producer), Inbox(consumer))
}

impl<T> Outbox<T> {
    /// Queues `item`, or gives it back when the queue is full or the other end is gone.
    pub fn offer(&mut self, item: T) -> Result<(), T> {
        if self.0.is_abandoned() {
            return Err(item);
        }
        self.0
            .push(item)
            .map_err(|rtrb::PushError::Full(item)| item)
    }
}

impl<T> Inbox<T> {
    /// The oldest queued item, if any.
    pub fn take(&mut self) -> Option<T> {
        self.0.pop().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_arrive_in_order_and_a_full_queue_gives_the_item_back() {
        let (mut outbox, mut inbox) = queue(2);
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
