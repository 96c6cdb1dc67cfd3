//! The immutable robot model: a serial chain of revolute joints, one rigid body per joint.
//!
//! Body `i` is the body moved by joint `i`; its frame is joint `i`'s frame (the child link's frame,
//! rotated by `q[i]` about the joint axis). Links attached by fixed joints are merged into the body
//! they hang from; a fixed chain after the last revolute joint defines the tip frame.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::spatial::{Inertia, Placement, skew};
use crate::urdf::{self, UrdfError};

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
    pub(crate) fn new(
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

/// The robot: a fixed-base serial chain of revolute joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The URDF robot name.
    pub name: String,
    /// Gravity in the base frame (m/s^2): (0, 0, -9.81).
    pub gravity: Vector3<f64>,
    joints: Vec<Joint>,
    joint_names: Vec<String>,
    bodies: Vec<Inertia>,
    tip: Placement,
    tip_link: String,
}

impl Model {
    /// Reads a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<Model, UrdfError> {
        let file = path.display().to_string();
        let xml = std::fs::read_to_string(path).map_err(|e| UrdfError::io(&file, &e))?;
        Self::from_urdf_str(&xml, &file)
    }

    /// Parses URDF text; `source` names it in errors (a file name).
    pub fn from_urdf_str(xml: &str, source: &str) -> Result<Model, UrdfError> {
        urdf::parse(xml, source)
    }

    /// Assembles a model from its parts (used by the URDF reader).
    pub(crate) fn from_parts(
        name: String,
        joints: Vec<Joint>,
        bodies: Vec<Inertia>,
        tip: Placement,
        tip_link: String,
    ) -> Self {
        let joint_names = joints.iter().map(|j| j.name.clone()).collect();
        Self {
            name,
            gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
            joints,
            joint_names,
            bodies,
            tip,
            tip_link,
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
        &self.tip
    }

    /// The name of the URDF link whose frame is the tip.
    pub fn tip_link(&self) -> &str {
        &self.tip_link
    }

    /// The middle of every joint's limits (the default initial posture).
    pub fn middle_posture(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.middle()).collect()
    }
}
