//! Helpers for the workspace-level tests that run several exoteach processes together.
