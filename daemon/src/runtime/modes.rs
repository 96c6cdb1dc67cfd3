//! The daemon's modes (idle, hold, teach, play, fault) and the table of allowed transitions.
