//! The URDF reader: fills a [`Model`] from a serial chain of revolute joints, fixed joints
//! anywhere. What it reads and what it rejects (naming the file, line, element and rule):
//! `sim-plant/README.md`.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use roxmltree::{Document, Node};

use crate::cholesky;
use crate::crba::crba;
use crate::data::Data;
use crate::model::{Body, Joint, Limits, Model, Tip};
use crate::spatial::{Inertia, Placement};

/// Why a URDF was rejected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("{file}:{line}:{column}: not well-formed XML: {message}")]
    Xml {
        /// The file.
        file: String,
        /// Line (1-based).
        line: u32,
        /// Column (1-based).
        column: u32,
        /// The XML parser's message.
        message: String,
    },
    /// An element breaks a rule (unsupported or non-physical).
    #[error("{file}:{line}: {element}: {rule}")]
    Invalid {
        /// The file.
        file: String,
        /// Line of the element (1-based).
        line: u32,
        /// The element, e.g. `<joint name="elbow">`.
        element: String,
        /// The rule it breaks.
        rule: String,
    },
}

/// Reads and parses a URDF file (named in errors as given).
pub fn from_file(path: &Path) -> Result<Model, UrdfError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(xml) => parse(&xml, &file),
        Err(source) => Err(UrdfError::Io { file, source }),
    }
}

struct Reader<'a> {
    doc: &'a Document<'a>,
    file: &'a str,
}

struct LinkInfo<'a, 'input> {
    node: Node<'a, 'input>,
    inertia: Inertia,
}

struct JointInfo<'a, 'input> {
    node: Node<'a, 'input>,
    name: String,
    revolute: bool,
    parent: String,
    child: String,
    origin: Placement,
}

/// `Rz(yaw) Ry(pitch) Rx(roll)`, the URDF `rpy` convention.
pub fn rpy_to_matrix(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

fn describe(node: Node) -> String {
    let tag = node.tag_name().name();
    let own = node
        .attribute("name")
        .map(|n| format!("<{tag} name=\"{n}\">"));
    match own {
        Some(s) => s,
        None => {
            let owner = node
                .ancestors()
                .skip(1)
                .find(|a| a.is_element() && a.attribute("name").is_some());
            match owner {
                Some(o) => format!(
                    "<{tag}> of <{} name=\"{}\">",
                    o.tag_name().name(),
                    o.attribute("name").unwrap_or_default()
                ),
                None => format!("<{tag}>"),
            }
        }
    }
}

impl<'a> Reader<'a> {
    fn err(&self, node: Node, rule: impl Into<String>) -> UrdfError {
        UrdfError::Invalid {
            file: self.file.to_string(),
            line: self.doc.text_pos_at(node.range().start).row,
            element: describe(node),
            rule: rule.into(),
        }
    }

    fn attr<'n>(&self, node: Node<'n, '_>, name: &str) -> Result<&'n str, UrdfError> {
        node.attribute(name)
            .ok_or_else(|| self.err(node, format!("missing attribute `{name}`")))
    }

    fn number(&self, node: Node, name: &str) -> Result<f64, UrdfError> {
        let text = self.attr(node, name)?;
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(
                node,
                format!("attribute `{name}` must be a finite number, got \"{text}\""),
            )),
        }
    }

    fn number_or(&self, node: Node, name: &str, default: f64) -> Result<f64, UrdfError> {
        if node.attribute(name).is_some() {
            self.number(node, name)
        } else {
            Ok(default)
        }
    }

    fn vector3(
        &self,
        node: Node,
        name: &str,
        default: Vector3<f64>,
    ) -> Result<Vector3<f64>, UrdfError> {
        let Some(text) = node.attribute(name) else {
            return Ok(default);
        };
        let parts: Vec<Option<f64>> = text
            .split_whitespace()
            .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        match parts.as_slice() {
            [Some(x), Some(y), Some(z)] => Ok(Vector3::new(*x, *y, *z)),
            _ => Err(self.err(
                node,
                format!("attribute `{name}` must be three finite numbers, got \"{text}\""),
            )),
        }
    }

    fn child<'n, 'i>(
        &self,
        node: Node<'n, 'i>,
        tag: &str,
    ) -> Result<Option<Node<'n, 'i>>, UrdfError> {
        let mut found = node
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == tag);
        let first = found.next();
        if let Some(second) = found.next() {
            return Err(self.err(
                second,
                format!("a second <{tag}>: only one is allowed here"),
            ));
        }
        Ok(first)
    }

    fn origin(&self, node: Node) -> Result<Placement, UrdfError> {
        match self.child(node, "origin")? {
            None => Ok(Placement::identity()),
            Some(o) => {
                let xyz = self.vector3(o, "xyz", Vector3::zeros())?;
                let rpy = self.vector3(o, "rpy", Vector3::zeros())?;
                Ok(Placement {
                    rotation: rpy_to_matrix(rpy.x, rpy.y, rpy.z),
                    translation: xyz,
                })
            }
        }
    }

    fn inertial(&self, link: Node) -> Result<Inertia, UrdfError> {
        let Some(inertial) = self.child(link, "inertial")? else {
            return Ok(Inertia::zero());
        };
        let origin = self.origin(inertial)?;
        let mass_node = self
            .child(inertial, "mass")?
            .ok_or_else(|| self.err(inertial, "missing <mass>"))?;
        let mass = self.number(mass_node, "value")?;
        if mass <= 0.0 {
            return Err(self.err(mass_node, format!("mass must be > 0, got {mass}")));
        }
        let i = self
            .child(inertial, "inertia")?
            .ok_or_else(|| self.err(inertial, "missing <inertia>"))?;
        let (ixx, iyy, izz) = (
            self.number(i, "ixx")?,
            self.number(i, "iyy")?,
            self.number(i, "izz")?,
        );
        let (ixy, ixz, iyz) = (
            self.number_or(i, "ixy", 0.0)?,
            self.number_or(i, "ixz", 0.0)?,
            self.number_or(i, "iyz", 0.0)?,
        );
        let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let eig = SymmetricEigen::new(tensor).eigenvalues;
        let mut p = [eig[0], eig[1], eig[2]];
        p.sort_by(f64::total_cmp);
        let scale = p[2].abs().max(f64::MIN_POSITIVE);
        if p[0] <= 1e-12 * scale || p[0] <= 0.0 {
            return Err(self.err(
                i,
                format!(
                    "inertia must be positive definite; principal moments are {:.6e}, {:.6e}, {:.6e}",
                    p[0], p[1], p[2]
                ),
            ));
        }
        if p[0] + p[1] < p[2] * (1.0 - 1e-9) {
            return Err(self.err(
                i,
                format!(
                    "principal moments {:.6e}, {:.6e}, {:.6e} break the triangle inequality \
                     (the two smallest must sum to at least the largest)",
                    p[0], p[1], p[2]
                ),
            ));
        }
        let rotated = origin.rotation * tensor * origin.rotation.transpose();
        Ok(Inertia::from_com(mass, origin.translation, rotated))
    }

    fn joint(&self, node: Node<'a, 'a>) -> Result<JointInfo<'a, 'a>, UrdfError> {
        let name = self.attr(node, "name")?.to_string();
        let kind = self.attr(node, "type")?;
        let revolute = match kind {
            "revolute" => true,
            "fixed" => false,
            other => {
                return Err(self.err(
                    node,
                    format!("joint type \"{other}\" is not supported (only revolute and fixed)"),
                ));
            }
        };
        if let Some(m) = self.child(node, "mimic")? {
            return Err(self.err(m, "mimic joints are not supported"));
        }
        let link_of = |tag: &str| -> Result<String, UrdfError> {
            let n = self
                .child(node, tag)?
                .ok_or_else(|| self.err(node, format!("missing <{tag}>")))?;
            Ok(self.attr(n, "link")?.to_string())
        };
        let parent = link_of("parent")?;
        let child = link_of("child")?;
        let origin = self.origin(node)?;
        Ok(JointInfo {
            node,
            name,
            revolute,
            parent,
            child,
            origin,
        })
    }

    fn revolute(&self, info: &JointInfo, placement: Placement) -> Result<Joint, UrdfError> {
        let node = info.node;
        let axis = match self.child(node, "axis")? {
            None => Vector3::x(),
            Some(a) => {
                let v = self.vector3(a, "xyz", Vector3::x())?;
                let norm = v.norm();
                if norm < 1e-9 {
                    return Err(self.err(a, "axis must not be zero"));
                }
                v / norm
            }
        };
        let l = self.child(node, "limit")?.ok_or_else(|| {
            self.err(
                node,
                "a revolute joint needs <limit lower upper effort velocity>",
            )
        })?;
        let limits = Limits {
            lower: self.number(l, "lower")?,
            upper: self.number(l, "upper")?,
            velocity: self.number(l, "velocity")?,
            effort: self.number(l, "effort")?,
        };
        if limits.lower > limits.upper {
            return Err(self.err(
                l,
                format!(
                    "lower ({}) must not exceed upper ({})",
                    limits.lower, limits.upper
                ),
            ));
        }
        if limits.velocity <= 0.0 {
            return Err(self.err(l, format!("velocity must be > 0, got {}", limits.velocity)));
        }
        if limits.effort < 0.0 {
            return Err(self.err(l, format!("effort must be >= 0, got {}", limits.effort)));
        }
        let (damping, friction) = match self.child(node, "dynamics")? {
            None => (0.0, 0.0),
            Some(d) => {
                let damping = self.number_or(d, "damping", 0.0)?;
                let friction = self.number_or(d, "friction", 0.0)?;
                if damping < 0.0 || friction < 0.0 {
                    return Err(self.err(d, "damping and friction must be >= 0"));
                }
                (damping, friction)
            }
        };
        Ok(Joint::new(
            info.name.clone(),
            placement,
            axis,
            limits,
            damping,
            friction,
        ))
    }
}

/// Parses URDF text into a [`Model`]; `file` names the source in errors.
pub fn parse(xml: &str, file: &str) -> Result<Model, UrdfError> {
    let doc = Document::parse(xml).map_err(|e| {
        let pos = e.pos();
        UrdfError::Xml {
            file: file.to_string(),
            line: pos.row,
            column: pos.col,
            message: e.to_string(),
        }
    })?;
    let r = Reader { doc: &doc, file };
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(r.err(robot, "the root element must be <robot>"));
    }
    let robot_name = robot.attribute("name").unwrap_or_default().to_string();

    let mut links: HashMap<String, LinkInfo> = HashMap::new();
    let mut link_order: Vec<String> = Vec::new();
    let mut joints: Vec<JointInfo> = Vec::new();
    for node in robot.children().filter(|n| n.is_element()) {
        match node.tag_name().name() {
            "link" => {
                let name = r.attr(node, "name")?.to_string();
                if links.contains_key(&name) {
                    return Err(r.err(node, format!("duplicate link name \"{name}\"")));
                }
                let inertia = r.inertial(node)?;
                link_order.push(name.clone());
                links.insert(name, LinkInfo { node, inertia });
            }
            "joint" => {
                let j = r.joint(node)?;
                if joints.iter().any(|o| o.name == j.name) {
                    return Err(r.err(node, format!("duplicate joint name \"{}\"", j.name)));
                }
                joints.push(j);
            }
            _ => {}
        }
    }

    // Topology: every joint names known links; every link has at most one parent joint and one
    // child joint; exactly one root.
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    let mut child_joint: HashMap<&str, usize> = HashMap::new();
    for (k, j) in joints.iter().enumerate() {
        for (role, link) in [("parent", &j.parent), ("child", &j.child)] {
            if !links.contains_key(link) {
                return Err(r.err(j.node, format!("{role} link \"{link}\" is not defined")));
            }
        }
        if j.parent == j.child {
            return Err(r.err(
                j.node,
                "a joint cannot connect a link to itself (closed loop)",
            ));
        }
        if let Some(&other) = parent_joint.get(j.child.as_str()) {
            return Err(r.err(
                j.node,
                format!(
                    "link \"{}\" is already the child of joint \"{}\": closed loops are not supported",
                    j.child, joints[other].name
                ),
            ));
        }
        parent_joint.insert(j.child.as_str(), k);
        if let Some(&other) = child_joint.get(j.parent.as_str()) {
            return Err(r.err(
                j.node,
                format!(
                    "link \"{}\" already has child joint \"{}\": branches are not supported (serial chains only)",
                    j.parent, joints[other].name
                ),
            ));
        }
        child_joint.insert(j.parent.as_str(), k);
    }
    let roots: Vec<&String> = link_order
        .iter()
        .filter(|l| !parent_joint.contains_key(l.as_str()))
        .collect();
    let root = match roots.as_slice() {
        [one] => (*one).clone(),
        [] => {
            return Err(r.err(
                robot,
                "no root link (every link has a parent joint: closed loop)",
            ));
        }
        many => {
            let names: Vec<String> = many.iter().map(|s| format!("\"{s}\"")).collect();
            return Err(r.err(
                links[many[1].as_str()].node,
                format!(
                    "several root links ({}): the links must form one chain",
                    names.join(", ")
                ),
            ));
        }
    };

    // Walk the chain from the root, merging fixed joints.
    let mut bodies: Vec<Body> = Vec::new();
    let mut acc = Placement::identity();
    let mut link = root.clone();
    let mut visited = 1usize;
    while let Some(&k) = child_joint.get(link.as_str()) {
        let j = &joints[k];
        let frame = acc.compose(&j.origin);
        let child_inertia = links[j.child.as_str()].inertia;
        if j.revolute {
            bodies.push(Body {
                joint: r.revolute(j, frame)?,
                inertia: child_inertia,
            });
            acc = Placement::identity();
        } else {
            acc = frame;
            if let Some(body) = bodies.last_mut() {
                body.inertia = body.inertia.add(&child_inertia.to_parent(&acc));
            }
        }
        link = j.child.clone();
        visited += 1;
    }
    if visited != link_order.len() {
        let stray = link_order.iter().find(|l| {
            let mut cur = l.as_str();
            let mut steps = 0;
            while let Some(&k) = parent_joint.get(cur) {
                cur = joints[k].parent.as_str();
                steps += 1;
                if steps > link_order.len() {
                    return true;
                }
            }
            false
        });
        let node = stray.map_or(robot, |s| links[s.as_str()].node);
        return Err(r.err(node, "this link is not connected to the root (closed loop)"));
    }
    if bodies.is_empty() {
        return Err(r.err(robot, "the robot has no revolute joint"));
    }
    let tip = Tip {
        link,
        placement: acc,
    };
    let model = Model::new(robot_name, bodies, tip);
    check_inertia_about_axes(&model, &r, &joints)?;
    Ok(model)
}

/// Every joint must move some inertia about its axis that the joints before it do not already
/// move (else the mass matrix is singular): the first vanishing Cholesky pivot of `M` at the
/// middle posture names the joint.
fn check_inertia_about_axes(
    model: &Model,
    r: &Reader,
    joints: &[JointInfo],
) -> Result<(), UrdfError> {
    let mut data = Data::new(model);
    crba(model, &mut data, &model.middle_posture());
    let scale = data.mass.diagonal().amax().max(f64::MIN_POSITIVE);
    cholesky::factorize(&data.mass, &mut data.chol);
    let Some(j) = cholesky::first_small_pivot(&data.chol, 1e-12 * scale) else {
        return Ok(());
    };
    let name = &model.joint(j).name;
    let node = joints
        .iter()
        .find(|info| &info.name == name)
        .map_or(r.doc.root_element(), |info| info.node);
    Err(r.err(
        node,
        "the bodies this joint moves have no inertia about its axis (add an <inertial>)",
    ))
}
