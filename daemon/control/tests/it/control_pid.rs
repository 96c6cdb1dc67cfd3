//! The PD/PID controller against closed forms: a critically damped PD on a known inertia, the
//! steady-state error of a PD under a constant load, the exact step response of the velocity
//! filter, anti-windup after a long saturation, saturation and configuration errors.

use exoteach_control::pid::{
    AntiWindup, Gains, GainsError, ModelTorque, Pid, PidConfig, VelocitySource,
};
use exoteach_control::{JointVec, Motion, joint_vec};
use shared_types::MAX_JOINTS;

/// A single joint `inertia * ddq = tau + load`, integrated exactly for a torque held constant
/// over each step (zero-order hold, as the controller's output is).
struct Inertia {
    inertia: f64,
    load: f64,
    q: f64,
    dq: f64,
}

impl Inertia {
    fn step(&mut self, tau: f64, h: f64) {
        let a = (tau + self.load) / self.inertia;
        self.q += self.dq * h + 0.5 * a * h * h;
        self.dq += a * h;
    }
}

/// Runs `pid` on one joint towards `target` (at rest) for `duration` s with period `h`, adding
/// `model` to every command; returns the positions after each step.
fn run(
    pid: &mut Pid,
    plant: &mut Inertia,
    target: f64,
    model: f64,
    h: f64,
    duration: f64,
) -> Vec<f64> {
    let reference = Motion::at_rest(&[target]);
    let model = joint_vec(&[model]);
    let mut out: JointVec = [0.0; MAX_JOINTS];
    let steps = (duration / h).round() as usize;
    let mut qs = Vec::with_capacity(steps);
    for _ in 0..steps {
        let m = Motion {
            q: joint_vec(&[plant.q]),
            dq: joint_vec(&[plant.dq]),
        };
        pid.update(&reference, &m, &model, h, &mut out);
        plant.step(out[0], h);
        qs.push(plant.q);
    }
    qs
}

fn unfiltered(mut c: PidConfig) -> PidConfig {
    c.derivative_cutoff_hz = f64::INFINITY;
    c
}

/// Largest deviation of a PD-controlled inertia from the critically damped closed form
/// `q(t) = q0 (1 + w t) exp(-w t)`, for a PD tuned with `kd_factor` times the critical Kd.
fn critical_deviation(kd_factor: f64) -> f64 {
    let (inertia, w, q0, h) = (0.5, 20.0, 0.3, 1e-4);
    let config = unfiltered(PidConfig::pd(
        &[inertia * w * w],
        &[kd_factor * 2.0 * inertia * w],
    ));
    let mut pid = Pid::new(Gains::new(&config, &[1e3]).unwrap());
    let mut plant = Inertia {
        inertia,
        load: 0.0,
        q: q0,
        dq: 0.0,
    };
    let qs = run(&mut pid, &mut plant, 0.0, 0.0, h, 1.0);
    qs.iter()
        .enumerate()
        .map(|(k, q)| {
            let t = (k + 1) as f64 * h;
            (q - q0 * (1.0 + w * t) * (-w * t).exp()).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn pd_on_a_known_inertia_is_critically_damped() {
    // The only difference from the continuous closed form is the sampling of the controller
    // (10 kHz): O(w h) = 0.2 % of q0 at most.
    let deviation = critical_deviation(1.0);
    assert!(deviation < 0.002 * 0.3, "deviation {deviation}");
    // The same bound fails for a Kd 10 % off the critical value: the test discriminates.
    assert!(critical_deviation(0.9) > 0.002 * 0.3);
    assert!(critical_deviation(1.1) > 0.002 * 0.3);
}

#[test]
fn pd_under_a_constant_load_settles_at_the_closed_form_offset_and_pid_removes_it() {
    let (inertia, load, kp, kd, target) = (0.5, -5.0, 200.0, 20.0, 0.4);
    let h = 1e-3;
    let pd = PidConfig::pd(&[kp], &[kd]);
    // The final position after `seconds` from rest at 0, and the controller.
    let settle = |config: &PidConfig, model_torque: f64, seconds: f64| {
        let mut pid = Pid::new(Gains::new(config, &[50.0]).unwrap());
        let mut plant = Inertia {
            inertia,
            load,
            q: 0.0,
            dq: 0.0,
        };
        let q = *run(&mut pid, &mut plant, target, model_torque, h, seconds)
            .last()
            .unwrap();
        (q, pid)
    };
    // PD: equilibrium where kp (q* - q) + load = 0.
    let (q, _) = settle(&pd, 0.0, 5.0);
    assert!((q - (target + load / kp)).abs() < 1e-9, "PD settles at {q}");
    // PD with a perfect model torque (gravity compensation) reaches the target.
    let (q, _) = settle(&pd, -load, 5.0);
    assert!((q - target).abs() < 1e-9, "compensated PD settles at {q}");
    // PID without a model: the integral takes the load.
    let mut pid_config = pd.clone();
    pid_config.ki = vec![1000.0];
    let (q, pid) = settle(&pid_config, 0.0, 10.0);
    assert!((q - target).abs() < 1e-6, "PID settles at {q}");
    assert!((1000.0 * pid.integral()[0] + load).abs() < 1e-3);
}

#[test]
fn velocity_filter_step_response_is_the_sampled_closed_form_even_with_jitter() {
    let cutoff_hz = 30.0;
    let wc = 2.0 * std::f64::consts::PI * cutoff_hz;
    let mut config = PidConfig::pd(&[0.0], &[1.0]);
    config.derivative_cutoff_hz = cutoff_hz;
    let mut pid = Pid::new(Gains::new(&config, &[1e9]).unwrap());
    pid.activate(&Motion::ZERO);
    let step = Motion {
        q: [0.0; MAX_JOINTS],
        dq: joint_vec(&[1.0]),
    };
    let mut out = [0.0; MAX_JOINTS];
    let mut t = 0.0;
    for k in 0..200 {
        // Periods jitter between 0.5 and 1.5 ms: the discretisation is exact for each.
        let h = 1e-3 * (1.0 + 0.5 * ((k * 7 % 11) as f64 / 5.0 - 1.0));
        t += h;
        pid.update(&Motion::ZERO, &step, &[0.0; MAX_JOINTS], h, &mut out);
        let expected = 1.0 - (-wc * t).exp();
        assert!(
            (pid.filtered_velocity()[0] - expected).abs() < 1e-12,
            "k {k}"
        );
        // The D term acts on the filtered measurement: tau = Kd (0 - v).
        assert!((out[0] + expected).abs() < 1e-12);
    }
}

#[test]
fn differentiated_velocity_of_a_ramp_is_the_closed_form_filtered_derivative() {
    // s / (1 + s / w_c) applied to q = r t gives r (1 - exp(-w_c t)), sampled exactly.
    let (cutoff_hz, r) = (20.0, 0.8);
    let wc = 2.0 * std::f64::consts::PI * cutoff_hz;
    let mut config = PidConfig::pd(&[0.0], &[1.0]);
    config.derivative_cutoff_hz = cutoff_hz;
    config.velocity = VelocitySource::Differentiated;
    let mut pid = Pid::new(Gains::new(&config, &[1e9]).unwrap());
    pid.activate(&Motion::ZERO);
    let mut out = [0.0; MAX_JOINTS];
    let mut t = 0.0;
    for k in 0..300 {
        let h = 1e-3 * (1.0 + 0.4 * ((k * 5 % 7) as f64 / 3.0 - 1.0));
        t += h;
        // The measured dq is wrong on purpose: this source must not read it.
        let m = Motion {
            q: joint_vec(&[r * t]),
            dq: joint_vec(&[-50.0]),
        };
        pid.update(&Motion::ZERO, &m, &[0.0; MAX_JOINTS], h, &mut out);
        let expected = r * (1.0 - (-wc * t).exp());
        assert!(
            (pid.filtered_velocity()[0] - expected).abs() < 1e-9,
            "k {k}"
        );
    }
}

#[test]
fn infinite_cutoff_passes_the_measured_velocity_through() {
    let config = unfiltered(PidConfig::pd(&[0.0], &[2.0]));
    let mut pid = Pid::new(Gains::new(&config, &[1e9]).unwrap());
    let m = Motion {
        q: [0.0; MAX_JOINTS],
        dq: joint_vec(&[0.7]),
    };
    let mut out = [0.0; MAX_JOINTS];
    pid.update(&Motion::ZERO, &m, &[0.0; MAX_JOINTS], 1e-3, &mut out);
    assert_eq!(out[0], -1.4);
}

/// Overshoot of a PID on an inertia after a 0.2 rad step, the arm blocked (held at rest, as by
/// an obstacle or the human) for the first `blocked` seconds while the output saturates, with a
/// generous integral clamp so that only the anti-windup scheme limits wind-up.
fn blocked_step_overshoot(anti_windup: AntiWindup, blocked: f64) -> f64 {
    let (inertia, w, h, target) = (0.5, 10.0, 1e-3, 0.2);
    let mut config = PidConfig::pd(&[3.0 * inertia * w * w], &[3.0 * inertia * w]);
    config.ki = vec![inertia * w * w * w];
    config.integral_limit = vec![1e3];
    config.anti_windup = anti_windup;
    let mut pid = Pid::new(Gains::new(&config, &[5.0]).unwrap());
    let mut plant = Inertia {
        inertia,
        load: 0.0,
        q: 0.0,
        dq: 0.0,
    };
    let blocked_steps = (blocked / h).round() as usize;
    let reference = Motion::at_rest(&[target]);
    let mut out = [0.0; MAX_JOINTS];
    let mut peak = f64::MIN;
    for k in 0..(blocked_steps + 5000) {
        let m = Motion {
            q: joint_vec(&[plant.q]),
            dq: joint_vec(&[plant.dq]),
        };
        pid.update(&reference, &m, &[0.0; MAX_JOINTS], h, &mut out);
        if k < blocked_steps {
            assert_eq!(out[0], 5.0, "saturated while blocked");
        } else {
            plant.step(out[0], h);
        }
        peak = peak.max(plant.q);
    }
    peak - target
}

#[test]
fn integral_does_not_wind_up_while_saturated() {
    // The same PID without the blocking: its own (linear) overshoot.
    let nominal = blocked_step_overshoot(AntiWindup::None, 0.0);
    let naive = blocked_step_overshoot(AntiWindup::None, 3.0);
    // The naive PID winds up (0.6 rad s of integral, 300 N m of integral torque).
    assert!(
        naive > 0.2 && naive > 5.0 * nominal,
        "naive {naive}, nominal {nominal}"
    );
    for scheme in [AntiWindup::Conditional, AntiWindup::BackCalculation] {
        let o = blocked_step_overshoot(scheme, 3.0);
        assert!(
            o < nominal + 0.01,
            "{scheme:?}: overshoot {o}, nominal {nominal}, naive {naive}"
        );
    }
}

#[test]
fn integral_clamp_bounds_the_integral_torque() {
    let mut config = PidConfig::pd(&[10.0], &[1.0]);
    config.ki = vec![100.0];
    config.integral_limit = vec![0.5];
    config.anti_windup = AntiWindup::None;
    let mut pid = Pid::new(Gains::new(&config, &[5.0]).unwrap());
    let mut out = [0.0; MAX_JOINTS];
    // A constant error of 1 rad for 10 s: the naive integral would be 10 rad s.
    for _ in 0..10_000 {
        pid.update(
            &Motion::at_rest(&[1.0]),
            &Motion::ZERO,
            &[0.0; MAX_JOINTS],
            1e-3,
            &mut out,
        );
        assert!(100.0 * pid.integral()[0] <= 0.5 + 1e-12);
    }
    assert!((100.0 * pid.integral()[0] - 0.5).abs() < 1e-12);
    assert_eq!(out[0], 5.0); // 10 + 0.5 saturated to 5
}

#[test]
fn output_is_saturated_to_each_joints_effort_and_unused_joints_are_zero() {
    let config = PidConfig::pd(&[100.0, 50.0, 10.0], &[5.0, 5.0, 5.0]);
    let effort = [3.0, 7.0, 1e3];
    let mut pid = Pid::new(Gains::new(&config, &effort).unwrap());
    let mut out = [f64::NAN; MAX_JOINTS];
    let mut worst = [0.0_f64; 3];
    for k in 0..400 {
        let x = (k as f64 * 0.37).sin() * 2.0;
        let reference = Motion::at_rest(&[x, -x, 0.5 * x]);
        let m = Motion {
            q: joint_vec(&[-x, x, 0.0]),
            dq: joint_vec(&[x * 3.0, -x, x]),
        };
        pid.update(
            &reference,
            &m,
            &joint_vec(&[x * 10.0, 0.0, 0.0]),
            1e-3,
            &mut out,
        );
        for j in 0..3 {
            assert!(out[j].abs() <= effort[j], "joint {j}: {}", out[j]);
            worst[j] = worst[j].max(out[j].abs());
        }
        assert!(out[3..].iter().all(|v| *v == 0.0));
    }
    // The first two joints do reach their limits exactly; the third never needs to.
    assert_eq!(worst[0], 3.0);
    assert_eq!(worst[1], 7.0);
    assert!(worst[2] < 1e3);
}

#[test]
fn non_finite_inputs_give_zero_torque_and_leave_the_state_unchanged() {
    let mut config = PidConfig::pd(&[10.0, 10.0], &[1.0, 1.0]);
    config.ki = vec![1.0, 1.0];
    let mut pid = Pid::new(Gains::new(&config, &[5.0, 5.0]).unwrap());
    let mut out = [0.0; MAX_JOINTS];
    let reference = Motion::at_rest(&[0.1, 0.1]);
    pid.update(
        &reference,
        &Motion::ZERO,
        &[0.0; MAX_JOINTS],
        1e-3,
        &mut out,
    );
    let before = pid.clone();
    let bad = Motion {
        q: joint_vec(&[f64::NAN, 0.0]),
        dq: joint_vec(&[0.0, f64::INFINITY]),
    };
    pid.update(&reference, &bad, &[0.0; MAX_JOINTS], 1e-3, &mut out);
    assert_eq!(&out[..2], &[0.0, 0.0]);
    assert_eq!(pid.integral(), before.integral());
    assert_eq!(pid.filtered_velocity(), before.filtered_velocity());
}

#[test]
fn configuration_is_strict_and_errors_name_the_field() {
    let ok: PidConfig = toml::from_str("kp = [100.0, 80.0]\nkd = [5.0, 4.0]\n").unwrap();
    assert_eq!(ok.anti_windup, AntiWindup::Conditional);
    assert_eq!(ok.derivative_cutoff_hz, 100.0);
    let unknown = toml::from_str::<PidConfig>("kp = [1.0]\nkd = [1.0]\nkq = [1.0]\n");
    assert!(unknown.unwrap_err().to_string().contains("kq"));
    let full: PidConfig = toml::from_str(
        "kp = [1.0]\nkd = [1.0]\nki = [2.0]\nintegral_limit = [0.5]\nanti_windup = \"back-calculation\"\n\
         tracking_time_s = 0.1\nmodel = \"inverse-dynamics\"\nvelocity = \"differentiated\"\n",
    )
    .unwrap();
    assert_eq!(full.anti_windup, AntiWindup::BackCalculation);
    assert_eq!(full.model, ModelTorque::InverseDynamics);
    assert_eq!(full.velocity, VelocitySource::Differentiated);
    assert!(
        toml::from_str::<PidConfig>("kp = [1.0]\nkd = [1.0]\nanti_windup = \"clamp\"\n").is_err()
    );
    let inf: PidConfig =
        toml::from_str("kp = [1.0]\nkd = [1.0]\nderivative_cutoff_hz = inf\n").unwrap();
    assert!(Gains::new(&inf, &[1.0]).is_ok());

    let length = Gains::new(&ok, &[1.0, 1.0, 1.0]).unwrap_err();
    assert_eq!(
        length,
        GainsError::Length {
            field: "kp",
            len: 2,
            expected: 3
        }
    );
    assert!(length.to_string().contains("control.kp"));
    let mut negative = ok.clone();
    negative.kd[1] = -1.0;
    assert_eq!(
        Gains::new(&negative, &[1.0, 1.0]).unwrap_err(),
        GainsError::Value {
            field: "kd",
            joint: 1,
            value: -1.0
        }
    );
    let mut cutoff = ok.clone();
    cutoff.derivative_cutoff_hz = 0.0;
    assert_eq!(
        Gains::new(&cutoff, &[1.0, 1.0]).unwrap_err(),
        GainsError::Cutoff(0.0)
    );
    assert_eq!(
        Gains::new(&ok, &[]).unwrap_err(),
        GainsError::JointCount { count: 0 }
    );
    assert!(matches!(
        Gains::new(&ok, &[1.0, 0.0]).unwrap_err(),
        GainsError::Value {
            field: "effort",
            joint: 1,
            ..
        }
    ));
}

/// Largest tracking error of a PD on an inertia following a minimum-jerk segment, with or
/// without the model's inverse dynamics `I ddq*` as feed-forward.
fn tracking_error(feed_forward: bool) -> f64 {
    use exoteach_control::minjerk::MinJerk;
    let (inertia, h) = (0.5, 1e-3);
    let pd = unfiltered(PidConfig::pd(&[100.0], &[14.0]));
    let mut pid = Pid::new(Gains::new(&pd, &[1e3]).unwrap());
    let segment = MinJerk::new(&[0.0], &[1.0], 1.0).unwrap();
    let mut plant = Inertia {
        inertia,
        load: 0.0,
        q: 0.0,
        dq: 0.0,
    };
    let (mut reference, mut ddq, mut tau) = (Motion::ZERO, [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    let mut worst: f64 = 0.0;
    for k in 0..1500 {
        segment.evaluate(k as f64 * h, &mut reference.q, &mut reference.dq, &mut ddq);
        worst = worst.max((reference.q[0] - plant.q).abs());
        let model = joint_vec(&[if feed_forward { inertia * ddq[0] } else { 0.0 }]);
        let m = Motion {
            q: joint_vec(&[plant.q]),
            dq: joint_vec(&[plant.dq]),
        };
        pid.update(&reference, &m, &model, h, &mut tau);
        plant.step(tau[0], h);
    }
    worst
}

#[test]
fn inverse_dynamics_feed_forward_removes_the_tracking_lag() {
    // Without feed-forward the PD lags by about I ddq* / Kp (peak ddq* = 5.77 rad/s^2 here).
    let pd_only = tracking_error(false);
    assert!(pd_only > 0.5 * 0.5 * 5.77 / 100.0, "PD error {pd_only}");
    // With the exact model torque only the sampling (torque held over 1 ms) is left.
    let with_ff = tracking_error(true);
    assert!(
        with_ff < 0.02 * pd_only,
        "feed-forward error {with_ff} vs {pd_only}"
    );
}

proptest::proptest! {
    #[test]
    fn output_is_finite_and_within_effort_for_any_finite_input(
        e in proptest::collection::vec(-1e6f64..1e6, 4),
        v in proptest::collection::vec(-1e6f64..1e6, 4),
        model in proptest::collection::vec(-1e6f64..1e6, 4),
        period in 0.0f64..0.1,
        steps in 1usize..20,
    ) {
        let mut config = PidConfig::pd(&[500.0, 1.0, 0.0, 80.0], &[5.0, 0.0, 2.0, 1.0]);
        config.ki = vec![100.0, 0.0, 5.0, 1e4];
        let effort = [10.0, 0.5, 200.0, 3.0];
        let mut pid = Pid::new(Gains::new(&config, &effort).unwrap());
        let reference = Motion::at_rest(&e);
        let m = Motion { q: [0.0; MAX_JOINTS], dq: joint_vec(&v) };
        let mut out = [0.0; MAX_JOINTS];
        for _ in 0..steps {
            pid.update(&reference, &m, &joint_vec(&model), period, &mut out);
            for j in 0..4 {
                proptest::prop_assert!(out[j].is_finite() && out[j].abs() <= effort[j]);
                proptest::prop_assert!((config.ki[j] * pid.integral()[j]).abs() <= effort[j] * (1.0 + 1e-12));
            }
        }
    }
}
