//! The immutable robot model: a serial chain of revolute joints, one rigid body per joint.
//! Body `i` is moved by joint `i` and its frame is joint `i`'s frame at angle `q[i]`; parsers
//! (the URDF reader) build it with [`Model::new`].

use nalgebra::{Matrix3, Vector3};

use crate::spatial::{Inertia, Placement, skew};

/// Standard gravity along the base's -z (m/s^2).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// A joint's limits from the URDF `<limit>` element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lower position limit (rad).
    pub lower: f64,
    /// Upper position limit (rad).
    pub upper: f64,
    /// Velocity limit (rad/s).
    pub velocity: f64,
    /// Effort limit (N m).
    pub effort: f64,
}

impl Limits {
    /// The middle of the position range.
    pub fn middle(&self) -> f64 {
        0.5 * (self.lower + self.upper)
    }
}

/// A revolute joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// Placement of the joint frame (at q = 0) in the parent body's frame; fixed joints between the
    /// previous revolute joint and this one are folded in.
    pub placement: Placement,
    /// Unit rotation axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position, velocity and effort limits.
    pub limits: Limits,
    /// Viscous damping (N m s/rad), URDF `<dynamics damping>`.
    pub damping: f64,
    /// Coulomb friction (N m), URDF `<dynamics friction>`.
    pub friction: f64,
    /// `R0 - R0 a a^T`, `R0 [a]x`, `R0 a a^T`: the joint rotation is
    /// `R(q) = cos q * k1 + sin q * k2 + k3` (Rodrigues, precomputed).
    pub(crate) rodrigues: [Matrix3<f64>; 3],
}

impl Joint {
    /// Builds a joint; `axis` must be a unit vector.
    pub fn new(
        name: String,
        placement: Placement,
        axis: Vector3<f64>,
        limits: Limits,
        damping: f64,
        friction: f64,
    ) -> Self {
        let r0 = placement.rotation;
        let aat = axis * axis.transpose();
        let rodrigues = [r0 - r0 * aat, r0 * skew(&axis), r0 * aat];
        Self {
            name,
            placement,
            axis,
            limits,
            damping,
            friction,
            rodrigues,
        }
    }

    /// The orientation of the body frame in the parent body frame at angle `q`.
    #[inline(always)]
    pub fn rotation(&self, q: f64) -> Matrix3<f64> {
        let (s, c) = q.sin_cos();
        let [k1, k2, k3] = &self.rodrigues;
        k1 * c + k2 * s + k3
    }
}

/// A rigid body of the chain and the revolute joint that moves it.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// The joint between the previous body (or the base) and this one.
    pub joint: Joint,
    /// The body's inertia in its frame, every link fixed to it merged in.
    pub inertia: Inertia,
}

/// The tip frame: a link's frame, fixed to the last body.
#[derive(Debug, Clone, PartialEq)]
pub struct Tip {
    /// The name of the link whose frame is the tip.
    pub link: String,
    /// The tip frame's placement in the last body's frame.
    pub placement: Placement,
}

/// The robot: a fixed-base serial chain of revolute joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The robot's name.
    pub name: String,
    /// Gravity in the base frame (m/s^2): (0, 0, -9.81).
    pub gravity: Vector3<f64>,
    joints: Vec<Joint>,
    joint_names: Vec<String>,
    bodies: Vec<Inertia>,
    tip: Tip,
}

impl Model {
    /// The chain of `bodies` (base to tip) ending at `tip`, under standard gravity.
    pub fn new(name: String, bodies: Vec<Body>, tip: Tip) -> Self {
        let (joints, bodies): (Vec<Joint>, Vec<Inertia>) =
            bodies.into_iter().map(|b| (b.joint, b.inertia)).unzip();
        let joint_names = joints.iter().map(|j| j.name.clone()).collect();
        Self {
            name,
            gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
            joints,
            joint_names,
            bodies,
            tip,
        }
    }

    /// The number of degrees of freedom (revolute joints).
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// The joint names in chain order (base to tip).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Joint `i` (chain order); panics if `i >= nv()` (use [`Model::joints`] to iterate).
    pub fn joint(&self, i: usize) -> &Joint {
        &self.joints[i]
    }

    /// All joints in chain order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The inertia of body `i` (with every fixed-attached link merged) in its frame; panics if
    /// `i >= nv()`.
    pub fn body_inertia(&self, i: usize) -> &Inertia {
        &self.bodies[i]
    }

    /// The tip frame's placement in the last body's frame.
    pub fn tip_placement(&self) -> &Placement {
        &self.tip.placement
    }

    /// The name of the link whose frame is the tip.
    pub fn tip_link(&self) -> &str {
        &self.tip.link
    }

    /// The middle of every joint's limits (the default initial posture).
    pub fn middle_posture(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.middle()).collect()
    }
}
