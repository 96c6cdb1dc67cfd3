//! The motions the simulated human has in mind, a path q(s) in joint space over a phase s in
//! [0, 1]: exo4 `reach` (minimum-jerk submovements per joint), planar2 `line` and `circle` (task
//! space paths through the arm's inverse kinematics).

use std::fmt;

use exoteach_control::minjerk::min_jerk;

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
    /// The joints it moves, in the robot's order.
    pub joints: Vec<String>,
    /// Duration of the motion at the nominal pace, seconds (rests excluded).
    pub nominal: f64,
    shape: Shape,
}

impl Task {
    /// The task `kind` (each belongs to one robot: reach to exo4, line and circle to planar2).
    pub fn new(kind: TaskKind) -> Self {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect();
        let sub = |from, to, delta| Submovement { from, to, delta };
        match kind {
            TaskKind::Reach => Task {
                kind,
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

    /// The robot the task is for (`exo4` or `planar2`).
    pub fn robot(&self) -> &'static str {
        match self.kind {
            TaskKind::Reach => "exo4",
            TaskKind::Line | TaskKind::Circle => "planar2",
        }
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
