//! Generality without Pinocchio: physical invariants on robots with rotated joint frames, fixed joints
//! mid-chain and after the tip, unaligned axes and full inertia tensors (tests/data/general5.urdf),
//! and on the shipped robots.

use crate::common::{Rng, max_diff, robot};
use nalgebra::DMatrix;
use sim_plant::data::Data;
use sim_plant::model::Model;
use sim_plant::{aba, cholesky, crba, energy, kinematics, rnea};

const ROBOTS: [&str; 3] = ["general5.urdf", "exo4.urdf", "planar2.urdf"];

fn mass_matrix(model: &Model, data: &mut Data, q: &[f64]) -> DMatrix<f64> {
    crba::crba(model, data, q);
    data.mass_matrix().clone()
}

fn total_energy(model: &Model, data: &mut Data, q: &[f64], dq: &[f64]) -> f64 {
    energy::kinetic(model, data, q, dq) + energy::potential(model, data, q)
}

#[test]
fn general_robot_is_read_as_described() {
    let model = robot("general5.urdf");
    assert_eq!(model.joint_names(), ["j1", "j2", "j3", "j4", "j5"]);
    assert_eq!(model.tip_link(), "tool");
    for j in model.joints() {
        assert!(
            (j.axis.norm() - 1.0).abs() < 1e-15,
            "{}: axis normalised",
            j.name
        );
    }
    let j3 = model.joint(2);
    assert!((j3.axis - nalgebra::Vector3::new(1.0, 1.0, 0.0).normalize()).norm() < 1e-15);
    assert_eq!(
        (model.joint(3).damping, model.joint(3).friction),
        (0.0, 0.0)
    );
    // The total mass of the moving bodies: l1..l5, bracket and sensor (the pedestal is the base).
    let mass: f64 = (0..model.nv()).map(|i| model.body_inertia(i).mass).sum();
    assert!((mass - (1.7 + 1.2 + 0.4 + 0.9 + 0.5 + 0.3 + 0.1)).abs() < 1e-12);
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_matches_rnea_columns() {
    let mut rng = Rng::new(1);
    for name in ROBOTS {
        let model = robot(name);
        let n = model.nv();
        let mut data = Data::new(&model);
        for _ in 0..20 {
            let q = rng.vector(n, -3.0, 3.0);
            let m = mass_matrix(&model, &mut data, &q);
            assert!((&m - m.transpose()).amax() < 1e-14, "{name}: symmetric");
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(
                eig.min() > 0.0,
                "{name}: positive definite, eigenvalues {eig}"
            );
            // Column j of M is RNEA(q, 0, e_j) - g(q): an independent route through Newton-Euler.
            let g = rnea::gravity(&model, &mut data, &q).to_vec();
            let zero = vec![0.0; n];
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                let col: Vec<f64> = rnea::rnea(&model, &mut data, &q, &zero, &e)
                    .iter()
                    .zip(&g)
                    .map(|(t, g)| t - g)
                    .collect();
                let ours: Vec<f64> = m.column(j).iter().copied().collect();
                assert!(max_diff(&col, &ours) < 1e-12, "{name}: column {j}");
            }
        }
    }
}

#[test]
fn inverse_dynamics_inverts_forward_dynamics() {
    let mut rng = Rng::new(2);
    for name in ROBOTS {
        let model = robot(name);
        let n = model.nv();
        let mut data = Data::new(&model);
        for _ in 0..50 {
            let (q, dq, tau) = (
                rng.vector(n, -3.0, 3.0),
                rng.vector(n, -4.0, 4.0),
                rng.vector(n, -10.0, 10.0),
            );
            let ddq = aba::aba(&model, &mut data, &q, &dq, &tau).to_vec();
            let ddq2 = cholesky::forward_dynamics(&model, &mut data, &q, &dq, &tau).to_vec();
            let scale = ddq.iter().fold(1.0_f64, |a, x| a.max(x.abs()));
            assert!(
                max_diff(&ddq, &ddq2) < 1e-10 * scale,
                "{name}: ABA vs CRBA+Cholesky"
            );
            let back = rnea::rnea(&model, &mut data, &q, &dq, &ddq).to_vec();
            assert!(
                max_diff(&back, &tau) < 1e-10,
                "{name}: RNEA(ABA(tau)) = tau: {back:?} vs {tau:?}"
            );
            // nonlinear effects = RNEA with zero acceleration.
            let nle = rnea::nonlinear_effects(&model, &mut data, &q, &dq).to_vec();
            let zero = vec![0.0; n];
            let id0 = rnea::rnea(&model, &mut data, &q, &dq, &zero).to_vec();
            assert_eq!(nle, id0);
        }
    }
}

#[test]
fn kinetic_energy_is_half_dq_m_dq() {
    let mut rng = Rng::new(3);
    for name in ROBOTS {
        let model = robot(name);
        let n = model.nv();
        let mut data = Data::new(&model);
        for _ in 0..30 {
            let (q, dq) = (rng.vector(n, -3.0, 3.0), rng.vector(n, -4.0, 4.0));
            let m = mass_matrix(&model, &mut data, &q);
            let v = nalgebra::DVector::from_column_slice(&dq);
            let expected = 0.5 * v.dot(&(&m * &v));
            let ke = energy::kinetic(&model, &mut data, &q, &dq);
            assert!(
                (ke - expected).abs() < 1e-12 * expected.max(1.0),
                "{name}: {ke} vs {expected}"
            );
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential() {
    let mut rng = Rng::new(4);
    let h = 1e-6;
    for name in ROBOTS {
        let model = robot(name);
        let n = model.nv();
        let mut data = Data::new(&model);
        for _ in 0..10 {
            let q = rng.vector(n, -3.0, 3.0);
            let g = rnea::gravity(&model, &mut data, &q).to_vec();
            for j in 0..n {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[j] += h;
                qm[j] -= h;
                let dv = (energy::potential(&model, &mut data, &qp)
                    - energy::potential(&model, &mut data, &qm))
                    / (2.0 * h);
                assert!(
                    (dv - g[j]).abs() < 1e-7,
                    "{name}: dV/dq{j} = {dv} vs g = {}",
                    g[j]
                );
            }
        }
    }
}

#[test]
fn power_balance_de_dt_equals_dq_tau() {
    let mut rng = Rng::new(5);
    let h = 1e-6;
    for name in ROBOTS {
        let model = robot(name);
        let n = model.nv();
        let mut data = Data::new(&model);
        for _ in 0..20 {
            let (q, dq, tau) = (
                rng.vector(n, -3.0, 3.0),
                rng.vector(n, -3.0, 3.0),
                rng.vector(n, -5.0, 5.0),
            );
            let ddq = aba::aba(&model, &mut data, &q, &dq, &tau).to_vec();
            let shifted = |s: f64| -> (Vec<f64>, Vec<f64>) {
                (
                    q.iter().zip(&dq).map(|(a, b)| a + s * b).collect(),
                    dq.iter().zip(&ddq).map(|(a, b)| a + s * b).collect(),
                )
            };
            let (qp, dqp) = shifted(h);
            let (qm, dqm) = shifted(-h);
            let de = (total_energy(&model, &mut data, &qp, &dqp)
                - total_energy(&model, &mut data, &qm, &dqm))
                / (2.0 * h);
            let power: f64 = dq.iter().zip(&tau).map(|(a, b)| a * b).sum();
            assert!(
                (de - power).abs() < 1e-6 * power.abs().max(1.0),
                "{name}: dE/dt = {de}, dq.tau = {power}"
            );
        }
    }
}

#[test]
fn tip_follows_the_last_fixed_frames() {
    // planar2 at q = 0 hangs straight down: tip 0.52 m below the base; with the elbow at 90 deg
    // (about -y, positive angles swing the link towards +x) the forearm points along +x.
    let model = robot("planar2.urdf");
    let mut data = Data::new(&model);
    let p = kinematics::tip_position(&model, &mut data, &[0.0, 0.0]);
    assert!((p - nalgebra::Vector3::new(0.0, 0.0, -0.52)).norm() < 1e-15);
    let p = kinematics::tip_position(&model, &mut data, &[0.0, std::f64::consts::FRAC_PI_2]);
    assert!(
        (p - nalgebra::Vector3::new(0.26, 0.0, -0.26)).norm() < 1e-12,
        "{p}"
    );
    // exo4: the hand is 0.2817 + 0.3551 m below the shoulder at q = 0.
    let model = robot("exo4.urdf");
    let mut data = Data::new(&model);
    let p = kinematics::tip_position(&model, &mut data, &[0.0; 4]);
    assert!((p - nalgebra::Vector3::new(0.0, 0.0, -0.6368)).norm() < 1e-15);
}
