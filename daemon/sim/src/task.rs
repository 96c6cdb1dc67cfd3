//! The motions the simulated human has in mind, a path q(s) in joint space over a phase s in
//! [0, 1]: exo4 `reach` (minimum-jerk submovements per joint), planar2 `line` and `circle` (task
//! space paths through the arm's inverse kinematics), and on any robot the generic reach and
//! return of [`Task::reach_and_return`].

use std::fmt;

use exoteach_control::minjerk::min_jerk;
use sim_plant::data::Data;
use sim_plant::model::{Limits, MissingLimit, Model};

use super::teacher::Impedance;

/// The generic reach goes this fraction of each joint's position range from the home posture.
pub const REACH_FRACTION: f64 = 0.2;
/// ... but at most this far (rad, or m on a prismatic joint: [`REACH_MAX_M`]).
pub const REACH_MAX_RAD: f64 = 0.8;
/// The largest reach of a prismatic joint, m.
pub const REACH_MAX_M: f64 = 0.1;
/// A continuous joint (no range) turns this far, rad.
pub const CONTINUOUS_REACH_RAD: f64 = 1.0;
/// The far posture keeps this much room from a limit (the tremor, the tracking error and the
/// daemon's soft margin), rad or m; at most a tenth of the range.
pub const REACH_ROOM: f64 = 0.15;
/// The generic reach's peak speed at the nominal pace, as a fraction of each velocity limit.
pub const REACH_SPEED_FRACTION: f64 = 0.25;
/// The generic reach's shortest nominal duration, s.
pub const REACH_MIN_SECONDS: f64 = 4.0;
/// Peak speed of a minimum-jerk move over its mean speed.
const MIN_JERK_PEAK: f64 = 1.875;

/// Length of both links of planar2, metres.
pub const PLANAR2_LINK: f64 = 0.26;

/// Which motion to teach.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskKind {
    /// exo4: reach forward and return to the rest posture.
    Reach,
    /// planar2: the broken line of the paper, in task space.
    Line,
    /// planar2: a circle in task space.
    Circle,
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TaskKind::Reach => "reach",
            TaskKind::Line => "line",
            TaskKind::Circle => "circle",
        })
    }
}

/// One joint's minimum-jerk submovement: `delta` radians over the phase interval [from, to].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Submovement {
    /// Phase at which it starts.
    pub from: f64,
    /// Phase at which it ends.
    pub to: f64,
    /// Displacement, radians.
    pub delta: f64,
}

/// The shape of a task's path.
#[derive(Debug, Clone, PartialEq)]
enum Shape {
    /// Per joint: rest angle and submovements.
    Joint(Vec<(f64, Vec<Submovement>)>),
    /// planar2: corners of a broken line in the x-z plane, a stop at each corner.
    Polyline(Vec<[f64; 2]>),
    /// planar2: centre, radius and start angle of a circle in the x-z plane.
    Circle {
        centre: [f64; 2],
        radius: f64,
        start: f64,
    },
}

/// A motion to teach: its joints, its nominal duration and its path in joint space.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Which task.
    pub kind: TaskKind,
    /// The robot's name.
    pub robot: String,
    /// The joints it moves, in the robot's order.
    pub joints: Vec<String>,
    /// Duration of the motion at the nominal pace, seconds (rests excluded).
    pub nominal: f64,
    /// The teacher's hand on this robot.
    pub hand: Impedance,
    shape: Shape,
}

/// A robot the generic task cannot be made for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// A limit the task needs is not given.
    #[error("{0} (for `exoteach sim --urdf`: in the file given with --config)")]
    Missing(#[from] MissingLimit),
    /// The home posture has the wrong number of angles.
    #[error("--q0 gives {given} values, the robot has {joints} moving joints ({names})")]
    HomeLength {
        /// Values given.
        given: usize,
        /// Moving joints.
        joints: usize,
        /// Their names, in order.
        names: String,
    },
    /// The home posture leaves no room to move a joint inside its limits.
    #[error(
        "joint \"{joint}\": the home posture {home} leaves no room inside its limits [{lower}, {upper}] \
         (keep {room} from each): give another --q0"
    )]
    NoRoom {
        /// The joint.
        joint: String,
        /// Its home angle.
        home: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
        /// The room kept from a limit.
        room: f64,
    },
}

impl Task {
    /// The task `kind` (each belongs to one robot: reach to exo4, line and circle to planar2).
    pub fn new(kind: TaskKind) -> Self {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect();
        let sub = |from, to, delta| Submovement { from, to, delta };
        let robot = match kind {
            TaskKind::Reach => "exo4",
            TaskKind::Line | TaskKind::Circle => "planar2",
        };
        let (robot, hand) = (robot.to_string(), Impedance::for_robot(robot));
        match kind {
            TaskKind::Reach => Task {
                kind,
                robot,
                hand,
                joints: names(&[
                    "shoulder_flexion",
                    "shoulder_abduction",
                    "shoulder_rotation",
                    "elbow_flexion",
                ]),
                nominal: 4.0,
                shape: Shape::Joint(vec![
                    (0.15, vec![sub(0.0, 0.45, 0.95), sub(0.55, 1.0, -0.95)]),
                    (0.15, vec![sub(0.05, 0.42, 0.30), sub(0.58, 0.97, -0.30)]),
                    (0.0, vec![sub(0.08, 0.45, 0.35), sub(0.55, 0.92, -0.35)]),
                    (
                        0.35,
                        vec![
                            sub(0.0, 0.25, 0.85),
                            sub(0.2, 0.47, -0.65),
                            sub(0.53, 0.8, 0.65),
                            sub(0.75, 1.0, -0.85),
                        ],
                    ),
                ]),
            },
            TaskKind::Line => Task {
                kind,
                robot,
                hand,
                joints: names(&["shoulder", "elbow"]),
                nominal: 3.6,
                shape: Shape::Polyline(vec![
                    [0.10, -0.40],
                    [0.25, -0.20],
                    [0.35, -0.30],
                    [0.40, -0.10],
                ]),
            },
            TaskKind::Circle => Task {
                kind,
                robot,
                hand,
                joints: names(&["shoulder", "elbow"]),
                nominal: 3.0,
                shape: Shape::Circle {
                    centre: [0.25, -0.28],
                    radius: 0.08,
                    start: 0.0,
                },
            },
        }
    }

    /// The generic reach and return on any robot: every moving joint goes from `home` (default:
    /// the middle of its range, 0 on a continuous joint) [`REACH_FRACTION`] of its range towards
    /// the side with more room and back, a continuous joint [`CONTINUOUS_REACH_RAD`], slowly
    /// enough for [`REACH_SPEED_FRACTION`] of its velocity limit; the hand is scaled to `model`.
    pub fn reach_and_return(model: &Model, home: Option<&[f64]>) -> Result<Task, TaskError> {
        let limits = model.complete_limits()?;
        let home = match home {
            Some(q) if q.len() != limits.len() => {
                return Err(TaskError::HomeLength {
                    given: q.len(),
                    joints: limits.len(),
                    names: model.joint_names().join(", "),
                });
            }
            Some(q) => q.to_vec(),
            None => limits.iter().map(Limits::middle).collect(),
        };
        let mut joints = Vec::with_capacity(limits.len());
        let mut nominal = REACH_MIN_SECONDS;
        for (i, (l, &q)) in limits.iter().zip(&home).enumerate() {
            let joint = model.joint(i);
            let delta = if l.lower.is_finite() && l.upper.is_finite() {
                let span = l.upper - l.lower;
                let cap = if joint.is_prismatic() {
                    REACH_MAX_M
                } else {
                    REACH_MAX_RAD
                };
                let room = REACH_ROOM.min(0.1 * span);
                let (up, down) = (l.upper - room - q, q - l.lower - room);
                let reach = (REACH_FRACTION * span).min(cap).min(up.max(down));
                if reach <= 0.0 || q < l.lower || q > l.upper {
                    return Err(TaskError::NoRoom {
                        joint: joint.name.clone(),
                        home: q,
                        lower: l.lower,
                        upper: l.upper,
                        room,
                    });
                }
                if up >= down { reach } else { -reach }
            } else {
                CONTINUOUS_REACH_RAD
            };
            // Out over 0.45 of the phase, back over 0.45: the peak speed is 1.875 |delta| / (0.45 T).
            let seconds = MIN_JERK_PEAK * delta.abs() / (0.45 * REACH_SPEED_FRACTION * l.velocity);
            nominal = nominal.max(seconds);
            let out = Submovement {
                from: 0.0,
                to: 0.45,
                delta,
            };
            let back = Submovement {
                from: 0.55,
                to: 1.0,
                delta: -delta,
            };
            joints.push((q, vec![out, back]));
        }
        let effort: Vec<f64> = limits.iter().map(|l| l.effort).collect();
        Ok(Task {
            kind: TaskKind::Reach,
            robot: model.name.clone(),
            joints: model.joint_names().to_vec(),
            nominal,
            hand: Impedance::scaled(&inertia_diagonal(model, &home), &effort),
            shape: Shape::Joint(joints),
        })
    }

    /// The robot the task is for.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// Number of joints.
    pub fn n_joints(&self) -> usize {
        self.joints.len()
    }

    /// The intended posture `q` and its derivative with respect to the phase `dq_ds` at phase `s`
    /// (clamped to [0, 1]). Both slices have [`Task::n_joints`] elements.
    pub fn eval(&self, s: f64, q: &mut [f64], dq_ds: &mut [f64]) {
        let s = s.clamp(0.0, 1.0);
        match &self.shape {
            Shape::Joint(joints) => {
                for ((rest, subs), (q, dq)) in joints.iter().zip(q.iter_mut().zip(dq_ds.iter_mut()))
                {
                    *q = *rest;
                    *dq = 0.0;
                    for m in subs {
                        let span = m.to - m.from;
                        let profile = min_jerk((s - m.from) / span);
                        let (p, dp) = (profile.position, profile.velocity);
                        *q += m.delta * p;
                        *dq += m.delta * dp / span;
                    }
                }
            }
            Shape::Polyline(corners) => {
                let lengths: Vec<f64> = corners.windows(2).map(|w| distance(w[0], w[1])).collect();
                let total: f64 = lengths.iter().sum();
                // The segment holding s, each taking a share of the phase proportional to its length.
                let mut start = 0.0;
                let mut segment = lengths.len() - 1;
                for (i, length) in lengths.iter().enumerate() {
                    if s <= start + length / total || i == lengths.len() - 1 {
                        segment = i;
                        break;
                    }
                    start += length / total;
                }
                let span = lengths[segment] / total;
                let profile = min_jerk((s - start) / span);
                let (p, dp) = (profile.position, profile.velocity);
                let (a, b) = (corners[segment], corners[segment + 1]);
                let point = [a[0] + p * (b[0] - a[0]), a[1] + p * (b[1] - a[1])];
                let rate = [dp / span * (b[0] - a[0]), dp / span * (b[1] - a[1])];
                planar2_map(point, rate, q, dq_ds);
            }
            Shape::Circle {
                centre,
                radius,
                start,
            } => {
                let profile = min_jerk(s);
                let (p, dp) = (profile.position, profile.velocity);
                let angle = start + std::f64::consts::TAU * p;
                let rate = std::f64::consts::TAU * dp;
                let point = [
                    centre[0] + radius * angle.sin(),
                    centre[1] - radius * angle.cos(),
                ];
                let velocity = [radius * angle.cos() * rate, radius * angle.sin() * rate];
                planar2_map(point, velocity, q, dq_ds);
            }
        }
    }

    /// The posture at the start of the motion.
    pub fn start(&self) -> Vec<f64> {
        self.posture(0.0)
    }

    /// The posture at phase `s`.
    pub fn posture(&self, s: f64) -> Vec<f64> {
        let mut q = vec![0.0; self.n_joints()];
        let mut dq = vec![0.0; self.n_joints()];
        self.eval(s, &mut q, &mut dq);
        q
    }
}

/// Each joint's inertia about its axis with the others held, the mass matrix's diagonal at `q`.
pub fn inertia_diagonal(model: &Model, q: &[f64]) -> Vec<f64> {
    let mut data = Data::new(model);
    sim_plant::crba::crba(model, &mut data, q);
    (0..model.nv())
        .map(|i| data.mass_matrix()[(i, i)])
        .collect()
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Maps a point of planar2's x-z plane and its rate to joint angles and rates.
fn planar2_map(point: [f64; 2], rate: [f64; 2], q: &mut [f64], dq: &mut [f64]) {
    let angles = planar2_ik(point);
    q[0] = angles[0];
    q[1] = angles[1];
    // dq = J^-1 dp, with det J = l1 l2 sin(q2) (away from zero on the elbow-up branch used here).
    let l = PLANAR2_LINK;
    let (c1, c12) = (angles[0].cos(), (angles[0] + angles[1]).cos());
    let (s1, s12) = (angles[0].sin(), (angles[0] + angles[1]).sin());
    let j = [[l * c1 + l * c12, l * c12], [l * s1 + l * s12, l * s12]];
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    dq[0] = (j[1][1] * rate[0] - j[0][1] * rate[1]) / det;
    dq[1] = (-j[1][0] * rate[0] + j[0][0] * rate[1]) / det;
}

/// planar2's forward kinematics: the tip (x, z) for joint angles (both about -y, q = 0 hanging
/// down): x = l1 sin q1 + l2 sin(q1 + q2), z = -l1 cos q1 - l2 cos(q1 + q2).
pub fn planar2_fk(q: [f64; 2]) -> [f64; 2] {
    let l = PLANAR2_LINK;
    [
        l * q[0].sin() + l * (q[0] + q[1]).sin(),
        -l * q[0].cos() - l * (q[0] + q[1]).cos(),
    ]
}

/// planar2's inverse kinematics on the branch q2 >= 0 (points out of reach are pulled onto the
/// workspace's border).
pub fn planar2_ik(point: [f64; 2]) -> [f64; 2] {
    let l = PLANAR2_LINK;
    // In the frame (a, b) = (x, -z) the arm is the textbook planar arm with angles from the b axis.
    let (a, b) = (point[0], -point[1]);
    let cos2 = ((a * a + b * b - 2.0 * l * l) / (2.0 * l * l)).clamp(-1.0, 1.0);
    let q2 = cos2.acos();
    let q1 = a.atan2(b) - (l * q2.sin()).atan2(l + l * cos2);
    [q1, q2]
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// (lower, upper) of every revolute joint of a URDF, in file order.
    pub(crate) fn urdf_limits(robot: &str) -> Vec<(String, f64, f64)> {
        let path = format!(
            "{}/../../config/robots/{robot}.urdf",
            env!("CARGO_MANIFEST_DIR")
        );
        let text = std::fs::read_to_string(&path).expect("the shipped URDF");
        let doc = roxmltree::Document::parse(&text).expect("well-formed URDF");
        doc.descendants()
            .filter(|n| n.has_tag_name("joint") && n.attribute("type") == Some("revolute"))
            .map(|joint| {
                let limit = joint
                    .children()
                    .find(|c| c.has_tag_name("limit"))
                    .expect("limit");
                let value = |k| {
                    limit
                        .attribute(k)
                        .and_then(|v: &str| v.parse().ok())
                        .expect(k)
                };
                (
                    joint.attribute("name").expect("name").to_string(),
                    value("lower"),
                    value("upper"),
                )
            })
            .collect()
    }

    #[test]
    fn every_task_stays_inside_its_robots_joint_limits_with_a_margin() {
        for kind in [TaskKind::Reach, TaskKind::Line, TaskKind::Circle] {
            let task = Task::new(kind);
            let limits = urdf_limits(task.robot());
            let names: Vec<&String> = limits.iter().map(|l| &l.0).collect();
            assert_eq!(names, task.joints.iter().collect::<Vec<_>>(), "{kind}");
            for i in 0..=1000 {
                let q = task.posture(i as f64 / 1000.0);
                for (j, (name, lower, upper)) in limits.iter().enumerate() {
                    // 0.1 rad: room for the tremor, the tracking error and the daemon's soft margin.
                    assert!(
                        q[j] > lower + 0.1 && q[j] < upper - 0.1,
                        "{kind} {name} {}",
                        q[j]
                    );
                }
            }
        }
    }

    fn robot(path: &str, edit: impl Fn(&str) -> String) -> Model {
        let path = format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).expect("a URDF");
        sim_plant::urdf::parse(&edit(&text), &path).expect("a robot")
    }

    fn ur5() -> Model {
        robot(
            "sim-plant/tests/data/robots/ur5/ur5_robot.urdf",
            str::to_string,
        )
    }

    fn exo4(edit: impl Fn(&str) -> String) -> Model {
        robot("config/robots/exo4.urdf", edit)
    }

    #[test]
    fn the_generic_reach_goes_a_fifth_of_each_range_towards_the_room_and_back() {
        // UR5: every range is 4 pi or 2 pi wide around 0, so each joint goes 0.8 rad (the cap)
        // up and back; the slowest joint (3.15 rad/s) sets the duration.
        let task = Task::reach_and_return(&ur5(), None).unwrap();
        assert_eq!(task.joints.len(), 6);
        assert_eq!(task.robot(), "ur5");
        let (start, far, end) = (task.start(), task.posture(0.5), task.posture(1.0));
        for j in 0..6 {
            assert_eq!((start[j], end[j]), (0.0, 0.0));
            assert!((far[j] - REACH_MAX_RAD).abs() < 1e-12, "{j}: {}", far[j]);
        }
        let nominal = MIN_JERK_PEAK * 0.8 / (0.45 * REACH_SPEED_FRACTION * 3.15);
        assert!((task.nominal - nominal).abs() < 1e-12 && nominal > REACH_MIN_SECONDS);
        // exo4 from the middle of its ranges: a fifth of each span, below the cap.
        let model = exo4(str::to_string);
        let task = Task::reach_and_return(&model, None).unwrap();
        let limits = model.complete_limits().unwrap();
        let far = task.posture(0.5);
        for (j, l) in limits.iter().enumerate() {
            let delta = REACH_FRACTION * (l.upper - l.lower);
            assert!((far[j] - (l.middle() + delta)).abs() < 1e-12, "{j}");
        }
        assert_eq!(task.nominal, REACH_MIN_SECONDS);
        // Home near the elbow's upper limit (2.4): it reaches down instead.
        let home = [1.0, 0.5, 0.0, 2.3];
        let task = Task::reach_and_return(&model, Some(&home)).unwrap();
        assert!((task.posture(0.5)[3] - (2.3 - 0.48)).abs() < 1e-12);
        assert_eq!(task.start(), home.to_vec());
    }

    #[test]
    fn the_generic_reach_turns_a_continuous_joint_and_refuses_a_home_without_room() {
        let model = exo4(|t| {
            t.replace(
                r#"<joint name="shoulder_rotation" type="revolute">"#,
                r#"<joint name="shoulder_rotation" type="continuous">"#,
            )
        });
        let task = Task::reach_and_return(&model, Some(&[1.0, 0.5, 7.0, 1.0])).unwrap();
        assert!((task.posture(0.5)[2] - (7.0 + CONTINUOUS_REACH_RAD)).abs() < 1e-12);
        let model = exo4(str::to_string);
        let refused = |home: &[f64]| Task::reach_and_return(&model, Some(home)).unwrap_err();
        for elbow in [2.5, -0.1] {
            let err = refused(&[1.0, 0.5, 0.0, elbow]);
            assert!(
                matches!(&err, TaskError::NoRoom { joint, .. } if joint == "elbow_flexion"),
                "{err}"
            );
        }
        let err = refused(&[1.0, 0.5]);
        assert!(
            err.to_string()
                .contains("--q0 gives 2 values, the robot has 4 moving joints (shoulder_flexion, "),
            "{err}"
        );
        // A limit the task needs and the URDF leaves out names the joint and the key.
        let model = exo4(|t| {
            t.replace(
                r#"effort="20" velocity="3"/>"#,
                r#"effort="20" velocity="0"/>"#,
            )
        });
        let err = Task::reach_and_return(&model, None)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("joint \"shoulder_rotation\" has no velocity limit")
                && err.contains("--config"),
            "{err}"
        );
    }

    #[test]
    fn the_generic_hand_is_a_critically_damped_two_hertz_spring_on_each_inertia() {
        let model = ur5();
        let task = Task::reach_and_return(&model, None).unwrap();
        let mass = inertia_diagonal(&model, &task.start());
        // The UR5's shoulder pan carries the whole arm, the last wrist joint only its flange.
        assert!(mass[0] > 100.0 * mass[5]);
        let w = std::f64::consts::TAU * 2.0;
        assert_eq!(mass.len(), 6);
        for (j, m) in mass.iter().enumerate() {
            let (k, d) = (task.hand.stiffness[j], task.hand.damping[j]);
            assert!((k / m - w * w).abs() < 1e-9 * w * w);
            // Damping ratio d / (2 sqrt(k m)) = 1.
            assert!((d / (2.0 * (k * m).sqrt()) - 1.0).abs() < 1e-12);
        }
        assert_eq!(task.hand.limit[0], 0.6 * 150.0);
        assert_eq!(task.hand.limit[5], 0.6 * 28.0);
    }

    #[test]
    fn the_phase_derivative_matches_finite_differences() {
        for kind in [TaskKind::Reach, TaskKind::Line, TaskKind::Circle] {
            let task = Task::new(kind);
            let n = task.n_joints();
            for s in [0.03, 0.2, 0.41, 0.5, 0.66, 0.9] {
                let (mut q, mut dq) = (vec![0.0; n], vec![0.0; n]);
                task.eval(s, &mut q, &mut dq);
                let h = 1e-6;
                let (a, b) = (task.posture(s - h), task.posture(s + h));
                for j in 0..n {
                    let fd = (b[j] - a[j]) / (2.0 * h);
                    assert!(
                        (fd - dq[j]).abs() < 1e-5 * (1.0 + dq[j].abs()),
                        "{kind} s={s} j={j}"
                    );
                }
            }
        }
    }

    #[test]
    fn reach_returns_to_its_rest_posture_and_moves_every_joint() {
        let task = Task::new(TaskKind::Reach);
        let (start, end) = (task.start(), task.posture(1.0));
        let mid = task.posture(0.5);
        for j in 0..4 {
            assert!((start[j] - end[j]).abs() < 1e-12);
            assert!((mid[j] - start[j]).abs() > 0.1, "joint {j} does not move");
        }
    }

    #[test]
    fn planar2_paths_follow_their_task_space_shapes() {
        // Inverse then forward kinematics gives the point back, on the elbow-positive branch.
        for point in [
            [0.1, -0.4],
            [0.25, -0.2],
            [0.4, -0.1],
            [-0.2, -0.3],
            [0.3, 0.2],
        ] {
            let q = planar2_ik(point);
            let p = planar2_fk(q);
            assert!(q[1] >= 0.0);
            assert!((p[0] - point[0]).abs() < 1e-12 && (p[1] - point[1]).abs() < 1e-12);
        }
        // The circle's tip stays on the circle; the line's tip passes through every corner.
        let circle = Task::new(TaskKind::Circle);
        for i in 0..=100 {
            let q = circle.posture(i as f64 / 100.0);
            let p = planar2_fk([q[0], q[1]]);
            assert!(((p[0] - 0.25).hypot(p[1] + 0.28) - 0.08).abs() < 1e-12);
        }
        let line = Task::new(TaskKind::Line);
        let corners = [[0.10, -0.40], [0.25, -0.20], [0.35, -0.30], [0.40, -0.10]];
        let path: Vec<[f64; 2]> = (0..=3000)
            .map(|i| {
                let q = line.posture(i as f64 / 3000.0);
                planar2_fk([q[0], q[1]])
            })
            .collect();
        for corner in corners {
            let nearest = path
                .iter()
                .map(|p| distance(*p, corner))
                .fold(f64::INFINITY, f64::min);
            assert!(nearest < 1e-6, "corner {corner:?}: {nearest}");
        }
    }
}
