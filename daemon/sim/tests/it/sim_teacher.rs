//! The simulated teacher on the simulated arm, in one process: the hand's impedance guiding the
//! plant's dynamics while gravity is compensated (what the daemon does in teach mode). The
//! demonstrations it produces must follow the intended motion closely, stay inside the joint
//! limits, and never come near the velocity limits at which the daemon's safety would fault.

use exoteach_sim::human::{Performance, Variation};
use exoteach_sim::prng::Rng;
use exoteach_sim::task::{Task, TaskKind};
use exoteach_sim::teacher::{Guide, Impedance};
use sim_plant::data::Data;
use sim_plant::rnea::gravity;
use sim_plant::simulator::{SimOptions, Simulator, State};

struct Run {
    /// RMS and max of intended minus actual angle over the demonstration, rad.
    rms: f64,
    max: f64,
    /// Largest |dq| / velocity limit.
    speed_ratio: f64,
    /// Smallest distance to a position limit, rad.
    margin: f64,
    /// Largest |tau_h| / hand limit.
    saturation: f64,
}

fn demonstrate(kind: TaskKind, seed: u64) -> Run {
    let task = Task::new(kind);
    let path = format!(
        "{}/../../config/robots/{}.urdf",
        env!("CARGO_MANIFEST_DIR"),
        task.robot()
    );
    let model = sim_plant::urdf::from_file(std::path::Path::new(&path)).unwrap();
    let n = model.nv();
    let mut data = Data::new(&model);
    let mut sim = Simulator::new(model.clone(), SimOptions::default()).unwrap();
    let performance = Performance::draw(
        &mut Rng::fork(seed, 0),
        &Variation::default(),
        task.nominal,
        n,
    );
    let guide = Guide::new(&task, &performance);
    let impedance = Impedance::for_robot(task.robot());
    let mut state = State::at_rest(task.start());
    let (mut q_h, mut dq_h, mut tau_h) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut sum, mut max, mut count) = (0.0f64, 0.0f64, 0usize);
    let (mut speed_ratio, mut margin, mut saturation) = (0.0f64, f64::INFINITY, 0.0f64);
    let steps = (guide.duration() / 1e-3).ceil() as usize;
    for k in 0..steps {
        let t = k as f64 * 1e-3;
        guide.reference(t, &mut q_h, &mut dq_h);
        impedance.torque(&q_h, &dq_h, &state.q, &state.dq, &mut tau_h);
        let g = gravity(&model, &mut data, &state.q).to_vec();
        let tau: Vec<f64> = (0..n).map(|j| g[j] + tau_h[j]).collect();
        for j in 0..n {
            let e = q_h[j] - state.q[j];
            sum += e * e;
            max = max.max(e.abs());
            count += 1;
            let limits = model.complete_limits().unwrap()[j];
            speed_ratio = speed_ratio.max(state.dq[j].abs() / limits.velocity);
            margin = margin
                .min(state.q[j] - limits.lower)
                .min(limits.upper - state.q[j]);
            saturation = saturation.max(tau_h[j].abs() / impedance.limit[j]);
        }
        sim.step(&mut state, &tau).unwrap();
    }
    Run {
        rms: (sum / count as f64).sqrt(),
        max,
        speed_ratio,
        margin,
        saturation,
    }
}

#[test]
fn demonstrations_follow_the_intention_within_limits() {
    for kind in [TaskKind::Reach, TaskKind::Line, TaskKind::Circle] {
        for seed in 1..=3 {
            let run = demonstrate(kind, seed);
            eprintln!(
                "{kind} seed {seed}: rms {:.2} deg, max {:.2} deg, speed {:.0} % of limit, margin {:.2} rad, hand {:.0} % of its limit",
                run.rms.to_degrees(),
                run.max.to_degrees(),
                100.0 * run.speed_ratio,
                run.margin,
                100.0 * run.saturation
            );
            // Within a degree RMS of what the human meant (the arm's inertia lags the hand).
            assert!(run.rms < 1f64.to_radians() && run.max < 3f64.to_radians());
            // Far from the daemon's velocity faults and inside the position limits.
            assert!(run.speed_ratio < 0.7 && run.margin > 0.05);
            // A comfortable hand: never at its torque limit in a normal demonstration.
            assert!(run.saturation < 1.0);
        }
    }
}
