//! Every (mode, event) pair of the daemon's mode machine, allowed and refused, written out here
//! independently of the table in `runtime::modes`.

use exoteach_control::modes::{Event, row, transition};
use shared_types::Mode;

use Event as E;
use Mode as M;

/// `Some(next)` where the event is accepted, `None` where it is refused.
const EXPECTED: [(Mode, Event, Option<Mode>); 45] = [
    (M::Idle, E::Hold, Some(M::Hold)),
    (M::Idle, E::Stop, Some(M::Idle)),
    (M::Idle, E::Reset, None),
    (M::Idle, E::Teach, Some(M::Teach)),
    (M::Idle, E::TeachStop, None),
    (M::Idle, E::Play, Some(M::Play)),
    (M::Idle, E::Train, Some(M::Idle)),
    (M::Idle, E::PlayFinished, None),
    (M::Idle, E::SafetyViolation, Some(M::Fault)),
    (M::Hold, E::Hold, Some(M::Hold)),
    (M::Hold, E::Stop, Some(M::Idle)),
    (M::Hold, E::Reset, None),
    (M::Hold, E::Teach, Some(M::Teach)),
    (M::Hold, E::TeachStop, None),
    (M::Hold, E::Play, Some(M::Play)),
    (M::Hold, E::Train, Some(M::Hold)),
    (M::Hold, E::PlayFinished, None),
    (M::Hold, E::SafetyViolation, Some(M::Fault)),
    (M::Teach, E::Hold, Some(M::Hold)),
    (M::Teach, E::Stop, Some(M::Idle)),
    (M::Teach, E::Reset, None),
    (M::Teach, E::Teach, None),
    (M::Teach, E::TeachStop, Some(M::Hold)),
    (M::Teach, E::Play, None),
    (M::Teach, E::Train, Some(M::Teach)),
    (M::Teach, E::PlayFinished, None),
    (M::Teach, E::SafetyViolation, Some(M::Fault)),
    (M::Play, E::Hold, Some(M::Hold)),
    (M::Play, E::Stop, Some(M::Idle)),
    (M::Play, E::Reset, None),
    (M::Play, E::Teach, None),
    (M::Play, E::TeachStop, None),
    (M::Play, E::Play, None),
    (M::Play, E::Train, Some(M::Play)),
    (M::Play, E::PlayFinished, Some(M::Hold)),
    (M::Play, E::SafetyViolation, Some(M::Fault)),
    (M::Fault, E::Hold, None),
    (M::Fault, E::Stop, None),
    (M::Fault, E::Reset, Some(M::Idle)),
    (M::Fault, E::Teach, None),
    (M::Fault, E::TeachStop, None),
    (M::Fault, E::Play, None),
    (M::Fault, E::Train, Some(M::Fault)),
    (M::Fault, E::PlayFinished, None),
    (M::Fault, E::SafetyViolation, Some(M::Fault)),
];

#[test]
fn every_mode_event_pair_is_allowed_or_refused_as_specified() {
    // The expectation covers each pair exactly once.
    for &mode in Mode::ALL {
        for event in Event::ALL {
            let n = EXPECTED
                .iter()
                .filter(|(m, e, _)| *m == mode && *e == event)
                .count();
            assert_eq!(n, 1, "({mode}, {event}) listed {n} times");
        }
    }
    for (mode, event, expected) in EXPECTED {
        match (transition(mode, event), expected) {
            (Ok(next), Some(want)) => assert_eq!(next, want, "({mode}, {event})"),
            (Err(refusal), None) => {
                // A refusal leaves the mode as it was and says why.
                assert_eq!((refusal.mode, refusal.event), (mode, event));
                assert!(!refusal.reason.is_empty());
                let text = refusal.to_string();
                assert!(
                    text.starts_with(&format!("{event} refused in {mode}: ")),
                    "{text}"
                );
            }
            (got, want) => panic!("({mode}, {event}): got {got:?}, expected {want:?}"),
        }
    }
}

#[test]
fn fault_is_latched_until_reset() {
    for &mode in Mode::ALL {
        assert_eq!(transition(mode, Event::SafetyViolation), Ok(Mode::Fault));
    }
    let leaving: Vec<Event> = Event::ALL
        .into_iter()
        .filter(|e| transition(Mode::Fault, *e).is_ok_and(|m| m != Mode::Fault))
        .collect();
    assert_eq!(leaving, [Event::Reset]);
    let refusal = transition(Mode::Fault, Event::Play).unwrap_err();
    assert!(refusal.reason.contains("reset"));
}

#[test]
fn every_mode_has_its_own_row_in_wire_order() {
    // The table's rows follow Mode::ALL, whose wire codes count from 1 without a gap.
    for (i, mode) in Mode::ALL.iter().enumerate() {
        assert_eq!(row(*mode), i, "{mode}");
        assert_eq!(mode.as_u32(), i as u32 + 1, "{mode}");
    }
    assert_eq!(Mode::ALL.len(), 5);
    assert_eq!(Mode::Fault.to_string(), "fault");
    assert_eq!(Event::TeachStop.to_string(), "teach-stop");
}
