//! The immutable robot model: a kinematic tree of 1-dof joints (revolute, continuous, prismatic),
//! one rigid body per joint, over a parent array. Joints (and bodies) are numbered depth-first from
//! the root in the order the URDF lists them, so a body's parent always has a smaller index; this
//! order is the order of every vector (`q`, `dq`, `tau`, CSV columns, the daemon's messages).

use nalgebra::{Matrix3, Vector3};

use crate::spatial::{Force, Inertia, Motion, Placement, skew};

/// Standard gravity along the base's -z (m/s^2).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// A joint's complete limits, as the safety layer and the drive need them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lower position limit (rad or m).
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
    /// Effort limit (N m or N).
    pub effort: f64,
}

impl Limits {
    /// The middle of the position range; 0 (clamped into the range) when it is unbounded.
    pub fn middle(&self) -> f64 {
        if self.lower.is_finite() && self.upper.is_finite() {
            0.5 * (self.lower + self.upper)
        } else {
            0.0_f64.clamp(self.lower, self.upper)
        }
    }
}

/// A position range `lower <= q <= upper` (rad or m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionRange {
    /// Lower limit.
    pub lower: f64,
    /// Upper limit.
    pub upper: f64,
}

impl PositionRange {
    /// The whole real line: a continuous joint's range.
    pub const UNBOUNDED: PositionRange = PositionRange {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
    };
}

/// The limits a URDF gives for one joint; `None` where the description leaves them out or at 0
/// (and for the position of a continuous joint).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointLimits {
    /// Position range.
    pub position: Option<PositionRange>,
    /// Velocity limit (> 0).
    pub velocity: Option<f64>,
    /// Effort limit (> 0).
    pub effort: Option<f64>,
}

impl JointLimits {
    /// The middle of the position range, 0 without one.
    pub fn middle(&self) -> f64 {
        self.position.map_or(0.0, |p| 0.5 * (p.lower + p.upper))
    }
}

/// A limit that a consumer needs and the robot description does not give.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "joint \"{joint}\" has no {} limit in the robot description (a value of 0 or a missing \
     attribute means \"not given\"); the safety layer needs one: set it in the URDF's <limit> or \
     in the daemon's configuration as `{}` under [limits.{joint}]",
    what.name(),
    what.keys()
)]
pub struct MissingLimit {
    /// The joint's name.
    pub joint: String,
    /// Which limit.
    pub what: LimitKind,
}

/// One of a joint's limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitKind {
    /// The position range (`lower`, `upper`).
    Position,
    /// The velocity bound.
    Velocity,
    /// The effort bound.
    Effort,
}

impl LimitKind {
    /// The limit's name in messages.
    pub fn name(self) -> &'static str {
        match self {
            LimitKind::Position => "position",
            LimitKind::Velocity => "velocity",
            LimitKind::Effort => "effort",
        }
    }

    /// The configuration keys under `[limits.<joint>]` that give it.
    pub fn keys(self) -> &'static str {
        match self {
            LimitKind::Position => "lower` and `upper",
            LimitKind::Velocity => "velocity",
            LimitKind::Effort => "effort",
        }
    }
}

/// How a joint moves its body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum JointKind {
    /// Rotation about the axis, within position limits.
    Revolute,
    /// Rotation about the axis without position limits (the angle is not wrapped).
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

/// A 1-dof joint of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// Placement of the joint frame (at q = 0) in the parent body's frame; fixed joints between the
    /// parent's moving joint and this one are folded in.
    pub placement: Placement,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// The limits the URDF gives.
    pub limits: JointLimits,
    /// Viscous damping (N m s/rad or N s/m), URDF `<dynamics damping>`.
    pub damping: f64,
    /// Coulomb friction (N m or N), URDF `<dynamics friction>`.
    pub friction: f64,
    /// `R0 - R0 a a^T`, `R0 [a]x`, `R0 a a^T`: a rotation is `R(q) = cos q * k1 + sin q * k2 + k3`
    /// (Rodrigues, precomputed).
    rodrigues: [Matrix3<f64>; 3],
    /// `R0 a`: a translation moves the body by `q R0 a` in the parent.
    shift: Vector3<f64>,
}

impl Joint {
    /// Builds a joint; `axis` must be a unit vector.
    pub fn new(
        name: String,
        kind: JointKind,
        placement: Placement,
        axis: Vector3<f64>,
        limits: JointLimits,
        damping: f64,
        friction: f64,
    ) -> Self {
        let r0 = placement.rotation;
        let aat = axis * axis.transpose();
        let rodrigues = [r0 - r0 * aat, r0 * skew(&axis), r0 * aat];
        Self {
            name,
            kind,
            placement,
            axis,
            limits,
            damping,
            friction,
            rodrigues,
            shift: r0 * axis,
        }
    }

    /// The joint's position range as its consumers take it: unbounded for a continuous joint
    /// (whatever its `<limit>` says), the URDF's otherwise, `None` where it gives none.
    pub fn position_range(&self) -> Option<PositionRange> {
        if self.kind == JointKind::Continuous {
            Some(PositionRange::UNBOUNDED)
        } else {
            self.limits.position
        }
    }

    /// Whether the joint translates (else it rotates).
    #[inline(always)]
    pub fn is_prismatic(&self) -> bool {
        self.kind == JointKind::Prismatic
    }

    /// The body frame's orientation and origin in the parent body frame at position `q`.
    #[inline(always)]
    pub fn transform(&self, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
        if self.is_prismatic() {
            (
                self.placement.rotation,
                self.placement.translation + self.shift * q,
            )
        } else {
            let (s, c) = q.sin_cos();
            let [k1, k2, k3] = &self.rodrigues;
            (k1 * c + k2 * s + k3, self.placement.translation)
        }
    }

    /// The joint's motion `S x` in the body frame for a joint velocity (or acceleration) `x`.
    #[inline(always)]
    pub fn motion(&self, x: f64) -> Motion {
        let mut m = Motion::zero();
        self.add_motion(&mut m, x);
        m
    }

    /// `m += S x`.
    #[inline(always)]
    pub fn add_motion(&self, m: &mut Motion, x: f64) {
        if self.is_prismatic() {
            m.v += self.axis * x;
        } else {
            m.w += self.axis * x;
        }
    }

    /// `S^T f`: the joint's share (torque or force) of a body-frame force.
    #[inline(always)]
    pub fn project(&self, f: &Force) -> f64 {
        if self.is_prismatic() {
            self.axis.dot(&f.f)
        } else {
            self.axis.dot(&f.n)
        }
    }
}

/// A rigid body of the tree and the joint that moves it.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// The body this one hangs from (`None`: the fixed base); smaller than this body's index.
    pub parent: Option<usize>,
    /// The joint between the parent body (or the base) and this one.
    pub joint: Joint,
    /// The body's inertia in its frame, every link fixed to it merged in.
    pub inertia: Inertia,
}

/// The tip frame: a link's frame, fixed to a body (or to the base).
#[derive(Debug, Clone, PartialEq)]
pub struct Tip {
    /// The name of the link whose frame is the tip.
    pub link: String,
    /// The body it is fixed to (`None`: the base).
    pub body: Option<usize>,
    /// The tip frame's placement in that body's frame.
    pub placement: Placement,
}

/// The robot: a fixed-base kinematic tree of 1-dof joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The robot's name.
    pub name: String,
    /// Gravity in the base frame (m/s^2): (0, 0, -9.81).
    pub gravity: Vector3<f64>,
    joints: Vec<Joint>,
    joint_names: Vec<String>,
    parents: Vec<Option<usize>>,
    bodies: Vec<Inertia>,
    tip: Tip,
}

impl Model {
    /// The tree of `bodies` (every parent before its children) with the `tip` frame, under
    /// standard gravity.
    ///
    /// # Panics
    /// If a body's parent index is not smaller than its own, or the tip's body does not exist.
    pub fn new(name: String, bodies: Vec<Body>, tip: Tip) -> Self {
        for (i, b) in bodies.iter().enumerate() {
            assert!(
                b.parent.is_none_or(|p| p < i),
                "body {i}: parent {:?} must come before it",
                b.parent
            );
        }
        assert!(tip.body.is_none_or(|b| b < bodies.len()), "tip body");
        let mut joints = Vec::with_capacity(bodies.len());
        let mut parents = Vec::with_capacity(bodies.len());
        let mut inertias = Vec::with_capacity(bodies.len());
        for b in bodies {
            joints.push(b.joint);
            parents.push(b.parent);
            inertias.push(b.inertia);
        }
        let joint_names = joints.iter().map(|j| j.name.clone()).collect();
        Self {
            name,
            gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
            joints,
            joint_names,
            parents,
            bodies: inertias,
            tip,
        }
    }

    /// The number of degrees of freedom (moving joints).
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// The joint names in model order (depth-first, URDF order).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Joint `i`; panics if `i >= nv()` (use [`Model::joints`] to iterate).
    pub fn joint(&self, i: usize) -> &Joint {
        &self.joints[i]
    }

    /// Overlays `given` on joint `name`'s limits (each limit given replaces the description's;
    /// the others are kept). Returns `false`, changing nothing, when no joint has that name.
    pub fn override_limits(&mut self, name: &str, given: &JointLimits) -> bool {
        let Some(joint) = self.joints.iter_mut().find(|j| j.name == name) else {
            return false;
        };
        let l = &mut joint.limits;
        l.position = given.position.or(l.position);
        l.velocity = given.velocity.or(l.velocity);
        l.effort = given.effort.or(l.effort);
        true
    }

    /// All joints in model order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The parent body of every body (`None`: the base), each smaller than its child.
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// The inertia of body `i` (with every fixed-attached link merged) in its frame; panics if
    /// `i >= nv()`.
    pub fn body_inertia(&self, i: usize) -> &Inertia {
        &self.bodies[i]
    }

    /// The tip frame.
    pub fn tip(&self) -> &Tip {
        &self.tip
    }

    /// The tip frame's placement in its body's frame.
    pub fn tip_placement(&self) -> &Placement {
        &self.tip.placement
    }

    /// The name of the link whose frame is the tip.
    pub fn tip_link(&self) -> &str {
        &self.tip.link
    }

    /// The middle of every joint's position range, 0 without one (the default initial posture).
    pub fn middle_posture(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.middle()).collect()
    }

    /// Every joint's complete limits, or the first joint and limit the description leaves out. A
    /// continuous joint's position range is unbounded (`-inf..inf`); its velocity and effort are
    /// needed like any other joint's.
    pub fn complete_limits(&self) -> Result<Vec<Limits>, MissingLimit> {
        self.joints
            .iter()
            .map(|j| {
                let missing = |what| MissingLimit {
                    joint: j.name.clone(),
                    what,
                };
                let p = j
                    .position_range()
                    .ok_or_else(|| missing(LimitKind::Position))?;
                Ok(Limits {
                    lower: p.lower,
                    upper: p.upper,
                    velocity: j
                        .limits
                        .velocity
                        .ok_or_else(|| missing(LimitKind::Velocity))?,
                    effort: j.limits.effort.ok_or_else(|| missing(LimitKind::Effort))?,
                })
            })
            .collect()
    }
}
