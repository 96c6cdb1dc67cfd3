//! Spatial algebra in 3-vector blocks (Featherstone): a motion is (angular, linear) and a force
//! (moment, force), both at a frame's origin in its axes; a [`Placement`] is a child frame's
//! orientation (`rotation`, its axes in parent coordinates) and origin in its parent.

use nalgebra::{Matrix3, Vector3};

/// A rigid placement of a frame in its parent: orientation and origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The frame's axes expressed in the parent (columns).
    pub rotation: Matrix3<f64>,
    /// The frame's origin in the parent.
    pub translation: Vector3<f64>,
}

impl Placement {
    /// The identity placement.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// `self * child`: the placement of `child` (given in `self`'s frame) in `self`'s parent.
    pub fn compose(&self, child: &Placement) -> Placement {
        Placement {
            rotation: self.rotation * child.rotation,
            translation: self.translation + self.rotation * child.translation,
        }
    }

    /// Maps a point given in this frame to the parent frame.
    pub fn act_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.translation + self.rotation * p
    }
}

/// A spatial motion (twist or acceleration): angular and linear parts at the frame origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Angular part.
    pub w: Vector3<f64>,
    /// Linear part (velocity of the point at the frame origin).
    pub v: Vector3<f64>,
}

/// A spatial force (wrench): moment about the frame origin and force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Force {
    /// Moment about the frame origin.
    pub n: Vector3<f64>,
    /// Force.
    pub f: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub fn zero() -> Self {
        Self {
            w: Vector3::zeros(),
            v: Vector3::zeros(),
        }
    }

    /// Expresses a parent-frame motion in a child frame placed at `x` in the parent.
    #[inline(always)]
    pub fn to_child(&self, rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> Motion {
        Motion {
            w: rotation.tr_mul(&self.w),
            v: rotation.tr_mul(&(self.v + self.w.cross(translation))),
        }
    }

    /// The motion cross product `self x m` (acting on a motion).
    #[inline(always)]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }

    /// The force cross product `self x* f` (acting on a force).
    #[inline(always)]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }

    /// The power of a force along this motion.
    #[inline(always)]
    pub fn dot(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
}

impl Force {
    /// The zero force.
    pub fn zero() -> Self {
        Self {
            n: Vector3::zeros(),
            f: Vector3::zeros(),
        }
    }

    /// Expresses a child-frame force (child placed at `rotation`, `translation`) in the parent.
    #[inline(always)]
    pub fn to_parent(&self, rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> Force {
        let f = rotation * self.f;
        Force {
            n: rotation * self.n + translation.cross(&f),
            f,
        }
    }
}

/// The rigid-body inertia of a body in its frame: mass, first moment `h = m c` and the rotational
/// inertia about the frame origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub mass: f64,
    /// First moment of mass `m c` (kg m), `c` the centre of mass.
    pub h: Vector3<f64>,
    /// Rotational inertia about the frame origin (kg m^2).
    pub io: Matrix3<f64>,
}

/// `-[a]x [b]x`, i.e. `(a . b) 1 - b a^T`.
fn neg_skew_skew(a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * a.dot(b) - b * a.transpose()
}

impl Inertia {
    /// No mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            h: Vector3::zeros(),
            io: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass and rotational inertia about the centre of mass (frame axes).
    pub fn from_com(mass: f64, com: Vector3<f64>, inertia_com: Matrix3<f64>) -> Self {
        Self {
            mass,
            h: com * mass,
            io: inertia_com + neg_skew_skew(&com, &com) * mass,
        }
    }

    /// The centre of mass (origin for a massless body).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.h / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// The rotational inertia about the centre of mass.
    pub fn inertia_com(&self) -> Matrix3<f64> {
        let c = self.com();
        self.io - neg_skew_skew(&c, &c) * self.mass
    }

    /// This inertia, given in a child frame placed at `x`, expressed in the parent frame.
    pub fn to_parent(&self, x: &Placement) -> Inertia {
        let r = &x.rotation;
        let p = &x.translation;
        let hr = r * self.h;
        let io = r * self.io * r.transpose()
            + neg_skew_skew(p, &hr)
            + neg_skew_skew(&hr, p)
            + neg_skew_skew(p, p) * self.mass;
        Inertia {
            mass: self.mass,
            h: hr + p * self.mass,
            io,
        }
    }

    /// The sum of two inertias in the same frame.
    pub fn add(&self, other: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + other.mass,
            h: self.h + other.h,
            io: self.io + other.io,
        }
    }

    /// The momentum `I m` of a motion.
    #[inline(always)]
    pub fn apply(&self, m: &Motion) -> Force {
        Force {
            n: self.io * m.w + self.h.cross(&m.v),
            f: m.v * self.mass + m.w.cross(&self.h),
        }
    }
}

/// A general symmetric spatial (articulated-body) inertia in 3x3 blocks:
/// `n = a w + b v`, `f = b^T w + c v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArticulatedInertia {
    /// Angular-angular block (symmetric).
    pub a: Matrix3<f64>,
    /// Angular-linear block.
    pub b: Matrix3<f64>,
    /// Linear-linear block (symmetric).
    pub c: Matrix3<f64>,
}

/// The skew-symmetric matrix `[v]x`.
#[inline(always)]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

impl ArticulatedInertia {
    /// Zero.
    pub fn zero() -> Self {
        Self {
            a: Matrix3::zeros(),
            b: Matrix3::zeros(),
            c: Matrix3::zeros(),
        }
    }

    /// The articulated inertia of a lone rigid body.
    #[inline(always)]
    pub fn from_rigid(i: &Inertia) -> Self {
        Self {
            a: i.io,
            b: skew(&i.h),
            c: Matrix3::from_diagonal_element(i.mass),
        }
    }

    /// The force `I m`.
    #[inline(always)]
    pub fn apply(&self, m: &Motion) -> Force {
        Force {
            n: self.a * m.w + self.b * m.v,
            f: self.b.tr_mul(&m.w) + self.c * m.v,
        }
    }

    /// Adds `X^T self X` to `target`: this inertia, given in a child frame placed at
    /// (`rotation`, `translation`) in the parent, expressed in the parent.
    #[inline(always)]
    pub fn add_to_parent(
        &self,
        rotation: &Matrix3<f64>,
        translation: &Vector3<f64>,
        target: &mut ArticulatedInertia,
    ) {
        let a1 = rotation * self.a * rotation.transpose();
        let b1 = rotation * self.b * rotation.transpose();
        let c1 = rotation * self.c * rotation.transpose();
        let p = skew(translation);
        let pc = p * c1;
        let bp = b1 * p;
        // A = A1 - B1 P + P B1^T - P C1 P, B = B1 + P C1, C = C1 (P^T = -P).
        target.a += a1 - bp - bp.transpose() - pc * p;
        target.b += b1 + pc;
        target.c += c1;
    }
}
