//! In fault the arm does not fall: the control step in a closed loop with the simulated exo4
//! (the plant's dynamics, friction and limits), after a soft-limit fault and after a watchdog
//! fault in hold. With gravity compensation of the measured posture plus damping the joints are
//! at rest under no net torque, so they stay where the fault found them; damping alone lets the
//! elbow sink (the reproduction: 2.38 -> 0.04 rad, 0.50 -> 0.09 rad).

use std::path::Path;

use exoteach_control::control_loop::{Command, ControlLoop, IdleTorque, LoopSetup, Sensed};
use exoteach_control::minjerk::ApproachConfig;
use exoteach_control::pid::{Gains, ModelTorque, Pid, PidConfig};
use exoteach_control::safety::{FaultTorque, SafetyConfig, SafetyLimits, StateStamp, joint_limits};
use exoteach_control::{Motion, joint_vec};
use shared_types::{FaultRule, Mode};
use sim_plant::model::Model;
use sim_plant::simulator::{SimOptions, Simulator, State};

const DT: f64 = 0.001;
const ELBOW: usize = 3;

fn model() -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/robots/exo4.urdf");
    sim_plant::urdf::from_file(Path::new(path)).expect("exo4")
}

/// The loop with the shipped gains and safety margins, faulting with `fault_torque`.
fn control(fault_torque: FaultTorque) -> ControlLoop {
    let model = model();
    let limits = joint_limits(&model).expect("exo4 gives every limit");
    let effort: Vec<f64> = limits.iter().map(|l| l.effort).collect();
    let pid = PidConfig::pd(&[400.0, 400.0, 60.0, 150.0], &[12.0, 12.0, 1.5, 5.0]);
    let safety = SafetyConfig {
        position_margin_rad: 0.02,
        fault_torque,
        ..SafetyConfig::default()
    };
    ControlLoop::new(
        LoopSetup {
            limits: SafetyLimits::new(&limits, &safety).expect("limits"),
            model,
            pid: Pid::new(Gains::new(&pid, &effort).expect("gains")),
            model_torque: ModelTorque::Gravity,
            approach: ApproachConfig::default(),
            idle: IdleTorque::Gravity,
            follow: exoteach_control::FollowConfig::default(),
        },
        10,
    )
}

/// What happens at a cycle of the closed loop.
#[derive(Clone, Copy, PartialEq)]
enum Event {
    /// Ask for hold.
    Hold,
    /// The state the loop reads is 25 ms old (past the 20 ms watchdog).
    Stale,
}

/// Runs the loop against the simulated arm from `q0` for `seconds`; returns the elbow angle of
/// every cycle and the fault rule at the end.
fn closed_loop(
    fault_torque: FaultTorque,
    q0: [f64; 4],
    events: &[(u64, Event)],
    seconds: f64,
) -> (Vec<f64>, Option<FaultRule>) {
    let mut core = control(fault_torque);
    let mut sim = Simulator::new(model(), SimOptions::default()).expect("simulator");
    let mut state = State::at_rest(q0.to_vec());
    let mut elbow = Vec::new();
    for k in 0..(seconds / DT) as u64 {
        let event = events.iter().find(|(at, _)| *at == k).map(|(_, e)| *e);
        if event == Some(Event::Hold) {
            assert_eq!(core.apply(Command::Hold), Ok(Mode::Hold));
        }
        let sensed = Sensed {
            motion: Motion {
                q: joint_vec(&state.q),
                dq: joint_vec(&state.dq),
            },
            age_ns: if event == Some(Event::Stale) {
                25_000_000
            } else {
                0
            },
            stamp: Some(StateStamp {
                seq: k,
                sim_time_ns: k * 1_000_000,
            }),
        };
        let tau = *core.update(k as f64 * DT, DT, &sensed);
        sim.step(&mut state, &tau[..4]).expect("step");
        elbow.push(state.q[ELBOW]);
    }
    (elbow, core.fault().map(|f| f.rule()))
}

/// The largest distance of the elbow from `from` over `angles`.
fn drift(angles: &[f64], from: f64) -> f64 {
    angles.iter().map(|q| (q - from).abs()).fold(0.0, f64::max)
}

#[test]
fn after_a_watchdog_fault_in_hold_the_elbow_stays_where_it_was_held() {
    let q0 = [0.0, 0.2, 0.0, 0.5];
    let events = [(10, Event::Hold), (500, Event::Stale)];
    let (held, rule) = closed_loop(FaultTorque::GravityDamping, q0, &events, 3.5);
    assert_eq!(rule, Some(FaultRule::StateTimeout));
    assert!(drift(&held[..500], 0.5) < 1e-3, "hold holds");
    // The stale cycle commands zero for one step: the elbow gains at most alpha dt of speed
    // (alpha = g / M, some 60 rad/s^2 here), which the damping D takes out over M / D: a drift
    // of about alpha dt M / D = 1 mrad, far inside 5 mrad.
    let after = drift(&held[500..], 0.5);
    assert!(after < 5e-3, "the elbow moved {after} rad in fault");
    // Damping alone lets it sink (the same run otherwise).
    let (sunk, _) = closed_loop(FaultTorque::Damping, q0, &events, 3.5);
    assert!(drift(&sunk[500..], 0.5) > 0.1, "damping only sinks");
}

#[test]
fn after_a_soft_limit_fault_the_elbow_stays_where_the_fault_found_it() {
    // Just past the elbow's soft upper limit (2.4 - 0.02 rad): the first cycle faults.
    let q0 = [0.0, 0.2, 0.0, 2.39];
    let (held, rule) = closed_loop(FaultTorque::GravityDamping, q0, &[], 3.0);
    assert_eq!(rule, Some(FaultRule::PositionLimit));
    let moved = drift(&held, 2.39);
    assert!(moved < 5e-3, "the elbow moved {moved} rad in fault");
    let (sunk, _) = closed_loop(FaultTorque::Damping, q0, &[], 3.0);
    assert!(drift(&sunk, 2.39) > 0.1, "damping only sinks");
    // Zero torque: it falls at once.
    let (fallen, _) = closed_loop(FaultTorque::Zero, q0, &[], 0.5);
    assert!(drift(&fallen, 2.39) > 0.1, "zero torque falls");
}
