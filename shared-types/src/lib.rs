//! The wire contract of exoteach: the `#[repr(C)]` messages exchanged over iceoryx2, the service
//! names under an instance prefix, the limits and the codes. No logic beyond validation helpers.

/// Largest number of joints any message can carry. Messages carry a count of the joints used.
pub const MAX_JOINTS: usize = 8;
