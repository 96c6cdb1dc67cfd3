//! Pins the wire layout of every message: size, alignment, the offset and size of every field, and
//! that the fields tile the struct with no implicit padding (the Python ctypes mirror and any
//! recorded data rely on it). The expected numbers are written out by hand from the field list;
//! a change here is a change of the wire contract and needs the mirror and the docs to follow.

use core::mem::{align_of, size_of};

use shared_types::*;

/// Checks size, alignment, the type name and each `(field, offset, size)` in order; the fields
/// must tile the struct exactly ([`crate::measure::fields`]).
macro_rules! layout {
    ($ty:ty, name $name:literal, size $size:literal, align $align:literal, [$(($field:ident, $off:literal, $fsize:literal)),+ $(,)?]) => {{
        assert_eq!(size_of::<$ty>(), $size, "size of {}", stringify!($ty));
        assert_eq!(align_of::<$ty>(), $align, "align of {}", stringify!($ty));
        assert_eq!(crate::measure::type_name::<$ty>(), $name);
        assert_eq!(
            crate::measure::fields!($ty, [$($field),+]),
            [$((stringify!($field), $off, $fsize)),+],
            "(field, offset, size) of {}", stringify!($ty)
        );
    }};
}

#[test]
fn capacities_are_pinned() {
    assert_eq!(MAX_JOINTS, 8);
    assert_eq!(SKILL_NAME_CAP, 32);
    assert_eq!(JOINT_NAME_CAP, 32);
    assert_eq!(REASON_CAP, 128);
    assert_eq!(DEMO_CHUNK_SAMPLES, 128);
}

#[test]
fn joint_state_layout() {
    layout!(JointState, name "exoteach::JointState", size 224, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (sim_time_ns, 16, 8), (count, 24, 4), (overruns, 28, 4),
        (q, 32, 64), (dq, 96, 64), (tau_applied, 160, 64),
    ]);
}

#[test]
fn joint_command_layout() {
    layout!(JointCommand, name "exoteach::JointCommand", size 96, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (state_seq, 16, 8), (count, 24, 4), (pad0, 28, 4), (tau, 32, 64),
    ]);
}

#[test]
fn interaction_torque_layout() {
    layout!(InteractionTorque, name "exoteach::InteractionTorque", size 96, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (state_seq, 16, 8), (count, 24, 4), (pad0, 28, 4),
        (tau, 32, 64),
    ]);
}

#[test]
fn control_request_layout() {
    layout!(ControlRequest, name "exoteach::ControlRequest", size 80, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (arg, 16, 8), (value, 24, 8), (assist, 32, 8), (kind, 40, 4),
        (flags, 44, 4), (skill, 48, 32),
    ]);
}

#[test]
fn control_response_layout() {
    layout!(ControlResponse, name "exoteach::ControlResponse", size 216, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (request_seq, 16, 8), (value, 24, 8), (code, 32, 4), (mode, 36, 4),
        (skill_index, 40, 4), (skill_count, 44, 4), (skill_demos, 48, 4), (skill_trained, 52, 4),
        (skill, 56, 32), (reason, 88, 128),
    ]);
}

#[test]
fn demo_chunk_layout() {
    layout!(DemoChunk, name "exoteach::DemoChunk", size 9560, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (upload_id, 16, 8), (checksum, 24, 8), (chunk_index, 32, 4),
        (last, 36, 4), (total_samples, 40, 4), (n_samples, 44, 4), (count, 48, 4), (pad0, 52, 4),
        (skill, 56, 32), (joint_names, 88, 256), (t, 344, 1024), (q, 1368, 8192),
    ]);
}

#[test]
fn demo_ack_layout() {
    layout!(DemoAck, name "exoteach::DemoAck", size 168, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (upload_id, 16, 8), (chunk_index, 24, 4), (code, 28, 4),
        (samples_received, 32, 4), (pad0, 36, 4), (reason, 40, 128),
    ]);
}

#[test]
fn daemon_status_layout() {
    layout!(DaemonStatus, name "exoteach::DaemonStatus", size 320, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (sim_time_ns, 16, 8), (cycles, 24, 8), (overruns, 32, 8),
        (command_failures, 40, 8), (lateness_median_ns, 48, 8), (lateness_p99_ns, 56, 8),
        (lateness_max_ns, 64, 8), (state_age_ns, 72, 8), (mode, 80, 4), (fault_joint, 84, 4),
        (fault_rule, 88, 4), (clock, 92, 4), (sched, 96, 4), (ready, 100, 4), (training, 104, 4),
        (skill_count, 108, 4), (count, 112, 4), (follow, 116, 4), (training_progress, 120, 8),
        (active_skill, 128, 32), (training_skill, 160, 32), (fault_reason, 192, 128),
    ]);
}

#[test]
fn tracking_sample_layout() {
    layout!(TrackingSample, name "exoteach::TrackingSample", size 376, align 8, [
        (seq, 0, 8), (stamp_ns, 8, 8), (sim_time_ns, 16, 8), (state_seq, 24, 8), (mode, 32, 4),
        (count, 36, 4), (q_des, 40, 64), (dq_des, 104, 64), (q, 168, 64), (dq, 232, 64), (tau, 296, 64),
        (phase, 360, 8), (phase_estimate, 368, 8),
    ]);
}
