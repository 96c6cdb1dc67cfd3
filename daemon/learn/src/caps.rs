//! What a skill file may hold: the caps training stays within and reading a file enforces. A leaf
//! module (it uses no other of the crate), so configuration, training and the skill file name them.

/// The most HMM states per joint a skill may have (training caps its models here; a file claiming
/// more is refused before its matrices are built).
pub const MAX_STATES: usize = 1024;

/// The most observation symbols (codewords) per joint a skill may have.
pub const MAX_SYMBOLS: usize = 1024;

/// The most HMM matrix entries (N^2 + N M over its joints) a skill may hold: 128 MiB, eight joints
/// at [`MAX_STATES`] and [`MAX_SYMBOLS`].
pub const MAX_HMM_ENTRIES: usize = 1 << 24;
