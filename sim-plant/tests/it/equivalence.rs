//! The same physical robot written three ways gives the same dynamics: plain links, a link split by
//! a mid-chain fixed joint, and a rotated joint frame whose axis, inertial frame and downstream
//! origins compensate (URDFs generated here; the parallel-axis theorem written out below).

use crate::common::{Rng, max_diff};
use nalgebra::{Matrix3, Rotation3, Vector3};
use sim_plant::data::Data;
use sim_plant::model::Model;
use sim_plant::{aba, crba, energy, kinematics, rnea};

#[derive(Clone, Copy)]
struct Frame {
    r: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Frame {
    fn new(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Frame {
            r: *Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).matrix(),
            p: Vector3::from(xyz),
        }
    }
    fn compose(&self, o: &Frame) -> Frame {
        Frame {
            r: self.r * o.r,
            p: self.p + self.r * o.p,
        }
    }
    fn inverse(&self) -> Frame {
        Frame {
            r: self.r.transpose(),
            p: -(self.r.transpose() * self.p),
        }
    }
    fn origin(&self) -> String {
        let (r, p, y) = Rotation3::from_matrix_unchecked(self.r).euler_angles();
        format!(
            "<origin xyz=\"{:?} {:?} {:?}\" rpy=\"{r:?} {p:?} {y:?}\"/>",
            self.p.x, self.p.y, self.p.z
        )
    }
}

#[derive(Clone, Copy)]
struct Body {
    mass: f64,
    /// Inertial frame (centre of mass and principal-ish axes) in the link frame.
    frame: Frame,
    /// Inertia about the centre of mass in the inertial frame.
    inertia: Matrix3<f64>,
}

impl Body {
    fn inertial(&self) -> String {
        let i = &self.inertia;
        format!(
            "<inertial>{}<mass value=\"{:?}\"/><inertia ixx=\"{:?}\" iyy=\"{:?}\" izz=\"{:?}\" ixy=\"{:?}\" ixz=\"{:?}\" iyz=\"{:?}\"/></inertial>",
            self.frame.origin(),
            self.mass,
            i[(0, 0)],
            i[(1, 1)],
            i[(2, 2)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 2)]
        )
    }

    /// Two bodies given in one link frame, combined (parallel-axis theorem); `inertia` in link axes.
    fn combine(a: &Body, b: &Body) -> Body {
        let m = a.mass + b.mass;
        let c = (a.frame.p * a.mass + b.frame.p * b.mass) / m;
        let mut inertia = Matrix3::zeros();
        for body in [a, b] {
            let d = body.frame.p - c;
            inertia += body.frame.r * body.inertia * body.frame.r.transpose()
                + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * body.mass;
        }
        Body {
            mass: m,
            frame: Frame {
                r: Matrix3::identity(),
                p: c,
            },
            inertia,
        }
    }

    /// This body expressed in a parent frame in which its link frame sits at `f`.
    fn moved(&self, f: &Frame) -> Body {
        Body {
            frame: f.compose(&self.frame),
            ..*self
        }
    }
}

fn joint(
    name: &str,
    kind: &str,
    parent: &str,
    child: &str,
    origin: &Frame,
    axis: Vector3<f64>,
) -> String {
    let extra = if kind == "revolute" {
        format!(
            "<axis xyz=\"{:?} {:?} {:?}\"/><limit lower=\"-2\" upper=\"2\" effort=\"30\" velocity=\"3\"/><dynamics damping=\"0.1\" friction=\"0.05\"/>",
            axis.x, axis.y, axis.z
        )
    } else {
        String::new()
    };
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>{}{extra}</joint>\n",
        origin.origin()
    )
}

fn link(name: &str, body: Option<&Body>) -> String {
    format!(
        "<link name=\"{name}\">{}</link>\n",
        body.map(Body::inertial).unwrap_or_default()
    )
}

fn inertia(d: [f64; 3], off: [f64; 3]) -> Matrix3<f64> {
    Matrix3::new(
        d[0], off[0], off[1], off[0], d[1], off[2], off[1], off[2], d[2],
    )
}

struct Spec {
    o1: Frame,
    o2: Frame,
    o3: Frame,
    tip: Frame,
    axes: [Vector3<f64>; 3],
    b1: Body,
    /// Link 2 as two halves: `b2a` in link 2's frame, `b2b` in the frame `split` of link 2.
    b2a: Body,
    b2b: Body,
    split: Frame,
    b3: Body,
}

fn spec() -> Spec {
    Spec {
        o1: Frame::new([0.0, 0.1, 0.2], [0.3, -0.2, 0.1]),
        o2: Frame::new([0.25, -0.05, 0.1], [0.5, 0.2, -0.7]),
        o3: Frame::new([0.1, 0.2, -0.15], [-0.3, 0.6, 0.4]),
        tip: Frame::new([0.05, 0.0, 0.12], [0.1, 0.2, 0.3]),
        axes: [
            Vector3::new(0.2, 0.3, 0.93),
            Vector3::new(-0.6, 0.8, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
        ],
        b1: Body {
            mass: 2.0,
            frame: Frame::new([0.05, 0.02, 0.1], [0.2, 0.1, 0.0]),
            inertia: inertia([0.03, 0.025, 0.02], [0.002, -0.001, 0.001]),
        },
        b2a: Body {
            mass: 1.1,
            frame: Frame::new([0.1, 0.0, 0.03], [0.0, 0.4, 0.2]),
            inertia: inertia([0.012, 0.01, 0.008], [0.001, 0.0, -0.0005]),
        },
        b2b: Body {
            mass: 0.7,
            frame: Frame::new([0.02, -0.03, 0.04], [0.5, -0.1, 0.3]),
            inertia: inertia([0.004, 0.005, 0.003], [-0.0003, 0.0002, 0.0001]),
        },
        split: Frame::new([0.12, 0.03, -0.02], [0.7, -0.3, 0.2]),
        b3: Body {
            mass: 0.6,
            frame: Frame::new([0.0, 0.08, 0.02], [0.1, 0.0, -0.4]),
            inertia: inertia([0.003, 0.002, 0.0025], [0.0, 0.0001, 0.0]),
        },
    }
}

fn wrap(links: String, joints: String) -> String {
    format!("<robot name=\"eq\">\n<link name=\"base\"/>\n{links}{joints}</robot>\n")
}

/// Link 2 as one link carrying the combined inertia.
fn plain(s: &Spec) -> String {
    let b2 = Body::combine(&s.b2a, &s.b2b.moved(&s.split));
    let links = link("l1", Some(&s.b1))
        + &link("l2", Some(&b2))
        + &link("l3", Some(&s.b3))
        + &link("tip", None);
    let joints = joint("j1", "revolute", "base", "l1", &s.o1, s.axes[0])
        + &joint("j2", "revolute", "l1", "l2", &s.o2, s.axes[1])
        + &joint("j3", "revolute", "l2", "l3", &s.o3, s.axes[2])
        + &joint("tip", "fixed", "l3", "tip", &s.tip, Vector3::zeros());
    wrap(links, joints)
}

/// Link 2 split by a fixed joint; j3 hangs from the second half.
fn split(s: &Spec) -> String {
    let links = link("l1", Some(&s.b1))
        + &link("l2", Some(&s.b2a))
        + &link("l2b", Some(&s.b2b))
        + &link("l3", Some(&s.b3))
        + &link("tip", None);
    let o3 = s.split.inverse().compose(&s.o3);
    let joints = joint("j1", "revolute", "base", "l1", &s.o1, s.axes[0])
        + &joint("j2", "revolute", "l1", "l2", &s.o2, s.axes[1])
        + &joint("split", "fixed", "l2", "l2b", &s.split, Vector3::zeros())
        + &joint("j3", "revolute", "l2b", "l3", &o3, s.axes[2])
        + &joint("tip", "fixed", "l3", "tip", &s.tip, Vector3::zeros());
    wrap(links, joints)
}

/// Joint 2's frame rotated by `q`; its axis, link 2's inertial frame and j3's origin compensate.
fn rotated(s: &Spec, q: &Frame) -> String {
    let b2 = Body::combine(&s.b2a, &s.b2b.moved(&s.split));
    let qi = q.inverse();
    let b2_rotated = b2.moved(&qi);
    let links = link("l1", Some(&s.b1))
        + &link("l2", Some(&b2_rotated))
        + &link("l3", Some(&s.b3))
        + &link("tip", None);
    let joints = joint("j1", "revolute", "base", "l1", &s.o1, s.axes[0])
        + &joint(
            "j2",
            "revolute",
            "l1",
            "l2",
            &s.o2.compose(q),
            q.r.transpose() * s.axes[1] * 2.5,
        )
        + &joint("j3", "revolute", "l2", "l3", &qi.compose(&s.o3), s.axes[2])
        + &joint("tip", "fixed", "l3", "tip", &s.tip, Vector3::zeros());
    wrap(links, joints)
}

fn assert_same_dynamics(a: &Model, b: &Model, what: &str) {
    let n = a.nv();
    assert_eq!(n, b.nv());
    let (mut da, mut db) = (Data::new(a), Data::new(b));
    let mut rng = Rng::new(11);
    for _ in 0..25 {
        let (q, dq, ddq) = (
            rng.vector(n, -2.0, 2.0),
            rng.vector(n, -3.0, 3.0),
            rng.vector(n, -5.0, 5.0),
        );
        crba::crba(a, &mut da, &q);
        crba::crba(b, &mut db, &q);
        assert!(
            (da.mass_matrix() - db.mass_matrix()).amax() < 1e-12,
            "{what}: mass matrix"
        );
        let (ta, tb) = (
            rnea::rnea(a, &mut da, &q, &dq, &ddq).to_vec(),
            rnea::rnea(b, &mut db, &q, &dq, &ddq).to_vec(),
        );
        assert!(
            max_diff(&ta, &tb) < 1e-11,
            "{what}: inverse dynamics {ta:?} vs {tb:?}"
        );
        let (fa, fb) = (
            aba::aba(a, &mut da, &q, &dq, &ta).to_vec(),
            aba::aba(b, &mut db, &q, &dq, &ta).to_vec(),
        );
        assert!(max_diff(&fa, &fb) < 1e-9, "{what}: forward dynamics");
        assert!(max_diff(&fa, &ddq) < 1e-9, "{what}: ABA inverts RNEA");
        let (pa, pb) = (
            kinematics::tip_position(a, &mut da, &q),
            kinematics::tip_position(b, &mut db, &q),
        );
        assert!((pa - pb).norm() < 1e-14, "{what}: tip position");
        let ea = energy::kinetic(a, &mut da, &q, &dq) + energy::potential(a, &mut da, &q);
        let eb = energy::kinetic(b, &mut db, &q, &dq) + energy::potential(b, &mut db, &q);
        assert!((ea - eb).abs() < 1e-12, "{what}: energy");
    }
}

#[test]
fn a_mid_chain_fixed_joint_splitting_a_link_changes_nothing() {
    let s = spec();
    let a = sim_plant::urdf::parse(&plain(&s), "plain").unwrap();
    let b = sim_plant::urdf::parse(&split(&s), "split").unwrap();
    assert_same_dynamics(&a, &b, "split link");
}

#[test]
fn a_rotated_joint_frame_with_compensating_axis_changes_nothing() {
    let s = spec();
    let a = sim_plant::urdf::parse(&plain(&s), "plain").unwrap();
    for rpy in [
        [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        [0.4, -1.1, 2.3],
        [3.0, 0.2, -0.5],
    ] {
        let q = Frame::new([0.0; 3], rpy);
        let b = sim_plant::urdf::parse(&rotated(&s, &q), "rotated").unwrap();
        assert_same_dynamics(&a, &b, &format!("rotated by rpy {rpy:?}"));
    }
}

#[test]
fn the_equivalence_check_detects_a_wrong_split() {
    // Sanity of the check itself: a split whose downstream origin is NOT compensated differs.
    let s = spec();
    let a = sim_plant::urdf::parse(&plain(&s), "plain").unwrap();
    let mut s2 = spec();
    s2.o3 = s.split.compose(&s.o3); // now j3 sits at split * split * o3 in the split robot
    let c = sim_plant::urdf::parse(&split(&s2), "wrong split").unwrap();
    let (mut da, mut dc) = (Data::new(&a), Data::new(&c));
    let q = [0.3, -0.4, 0.5];
    crba::crba(&a, &mut da, &q);
    crba::crba(&c, &mut dc, &q);
    assert!((da.mass_matrix() - dc.mass_matrix()).amax() > 1e-4);
}
