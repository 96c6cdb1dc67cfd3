//! The URDF reader: fills a [`Model`] from a kinematic tree of revolute, continuous, prismatic
//! and fixed joints. What it reads, what it warns about and what it rejects (naming the file,
//! line, element and rule): `sim-plant/README.md`.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use roxmltree::{Document, Node};

use crate::cholesky;
use crate::crba::crba;
use crate::data::Data;
use crate::model::{Body, Joint, JointKind, JointLimits, Model, PositionRange, Tip};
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

/// Something the reader accepted but a user should know (a limit left out, read as "not given").
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfWarning {
    /// The file.
    pub file: String,
    /// Line of the element (1-based).
    pub line: u32,
    /// The element, e.g. `<limit> of <joint name="elbow">`.
    pub element: String,
    /// What was assumed.
    pub message: String,
}

impl fmt::Display for UrdfWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}: {}: {}",
            self.file, self.line, self.element, self.message
        )
    }
}

/// A parsed robot and the reader's warnings.
#[derive(Debug, Clone)]
pub struct Urdf {
    /// The robot.
    pub model: Model,
    /// Limits read as "not given", in file order.
    pub warnings: Vec<UrdfWarning>,
}

/// Reads and parses a URDF file (named in errors as given).
pub fn from_file(path: &Path) -> Result<Model, UrdfError> {
    read_file(path).map(|u| u.model)
}

/// Reads and parses a URDF file, with the warnings.
pub fn read_file(path: &Path) -> Result<Urdf, UrdfError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(xml) => read(&xml, &file),
        Err(source) => Err(UrdfError::Io { file, source }),
    }
}

/// Parses URDF text into a [`Model`]; `file` names the source in errors.
pub fn parse(xml: &str, file: &str) -> Result<Model, UrdfError> {
    read(xml, file).map(|u| u.model)
}

struct Reader<'a> {
    doc: &'a Document<'a>,
    file: &'a str,
    warnings: std::cell::RefCell<Vec<UrdfWarning>>,
}

struct LinkInfo<'a, 'input> {
    node: Node<'a, 'input>,
    inertia: Inertia,
}

struct JointInfo<'a, 'input> {
    node: Node<'a, 'input>,
    name: String,
    /// `None`: fixed.
    kind: Option<JointKind>,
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

    fn warn(&self, node: Node, message: impl Into<String>) {
        self.warnings.borrow_mut().push(UrdfWarning {
            file: self.file.to_string(),
            line: self.doc.text_pos_at(node.range().start).row,
            element: describe(node),
            message: message.into(),
        });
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

    /// A link's `<inertial>` (none: massless, a frame); only the mass is checked here, the inertia
    /// where it matters (the body a moving joint carries, and the mass matrix).
    fn inertial(&self, link: Node) -> Result<Inertia, UrdfError> {
        let Some(inertial) = self.child(link, "inertial")? else {
            return Ok(Inertia::zero());
        };
        let origin = self.origin(inertial)?;
        let mass_node = self
            .child(inertial, "mass")?
            .ok_or_else(|| self.err(inertial, "missing <mass>"))?;
        let mass = self.number(mass_node, "value")?;
        if mass < 0.0 {
            return Err(self.err(mass_node, format!("mass must be >= 0, got {mass}")));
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
        let rotated = origin.rotation * tensor * origin.rotation.transpose();
        Ok(Inertia::from_com(mass, origin.translation, rotated))
    }

    fn joint(&self, node: Node<'a, 'a>) -> Result<JointInfo<'a, 'a>, UrdfError> {
        let name = self.attr(node, "name")?.to_string();
        let kind = match self.attr(node, "type")? {
            "revolute" => Some(JointKind::Revolute),
            "continuous" => Some(JointKind::Continuous),
            "prismatic" => Some(JointKind::Prismatic),
            "fixed" => None,
            "floating" => {
                return Err(self.err(
                    node,
                    "joint type \"floating\" is not supported: the base is fixed to the world \
                     (a free-flying base needs a floating-base model)",
                ));
            }
            "planar" => {
                return Err(self.err(
                    node,
                    "joint type \"planar\" is not supported (3 dof): write it as two prismatic \
                     joints and a revolute joint",
                ));
            }
            other => {
                return Err(self.err(
                    node,
                    format!(
                        "joint type \"{other}\" is not supported (revolute, continuous, prismatic, fixed)"
                    ),
                ));
            }
        };
        if let Some(m) = self.child(node, "mimic")? {
            let leader = m.attribute("joint").unwrap_or_default();
            return Err(self.err(
                m,
                format!(
                    "mimic joints are not supported: joint \"{name}\" would follow \"{leader}\"; \
                     remove <mimic> to make it an independent joint"
                ),
            ));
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
            kind,
            parent,
            child,
            origin,
        })
    }

    /// A limit attribute: `None` (with a warning) when missing or 0, an error when negative.
    fn positive_limit(&self, l: Node, name: &str, unit: &str) -> Result<Option<f64>, UrdfError> {
        let v = self.number_or(l, name, 0.0)?;
        if v < 0.0 {
            return Err(self.err(l, format!("{name} must be >= 0, got {v}")));
        }
        if v == 0.0 {
            self.warn(
                l,
                format!("no {name} limit ({unit}; 0 or missing reads as \"not given\")"),
            );
            return Ok(None);
        }
        Ok(Some(v))
    }

    fn limits(&self, node: Node, kind: JointKind) -> Result<JointLimits, UrdfError> {
        let Some(l) = self.child(node, "limit")? else {
            self.warn(
                node,
                "no <limit>: position, velocity and effort limits not given",
            );
            return Ok(JointLimits::default());
        };
        let (lin, rot) = ("m, m/s, N", "rad, rad/s, N m");
        let unit = if kind == JointKind::Prismatic {
            lin
        } else {
            rot
        };
        let position = if kind == JointKind::Continuous {
            None
        } else {
            let lower = self.number_or(l, "lower", 0.0)?;
            let upper = self.number_or(l, "upper", 0.0)?;
            if lower > upper {
                return Err(self.err(
                    l,
                    format!("lower ({lower}) must not exceed upper ({upper})"),
                ));
            }
            if lower == 0.0 && upper == 0.0 {
                self.warn(
                    l,
                    format!(
                        "no position limits ({unit}; lower = upper = 0 reads as \"not given\")"
                    ),
                );
                None
            } else {
                Some(PositionRange { lower, upper })
            }
        };
        Ok(JointLimits {
            position,
            velocity: self.positive_limit(l, "velocity", unit)?,
            effort: self.positive_limit(l, "effort", unit)?,
        })
    }

    fn moving(
        &self,
        info: &JointInfo,
        kind: JointKind,
        placement: Placement,
    ) -> Result<Joint, UrdfError> {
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
        let limits = self.limits(node, kind)?;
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
            kind,
            placement,
            axis,
            limits,
            damping,
            friction,
        ))
    }
}

/// Parses URDF text into a [`Model`] and the warnings; `file` names the source in errors.
pub fn read(xml: &str, file: &str) -> Result<Urdf, UrdfError> {
    let doc = Document::parse(xml).map_err(|e| {
        let pos = e.pos();
        UrdfError::Xml {
            file: file.to_string(),
            line: pos.row,
            column: pos.col,
            message: e.to_string(),
        }
    })?;
    let r = Reader {
        doc: &doc,
        file,
        warnings: Default::default(),
    };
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

    // Topology: every joint names known links; every link has at most one parent joint; exactly
    // one root; every link reachable from it (a tree).
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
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
                    "link \"{}\" is already the child of joint \"{}\": closed loops are not \
                     supported (a link has one parent)",
                    j.child, joints[other].name
                ),
            ));
        }
        parent_joint.insert(j.child.as_str(), k);
        children.entry(j.parent.as_str()).or_default().push(k);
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
                    "several root links ({}): the links must form one tree",
                    names.join(", ")
                ),
            ));
        }
    };

    // Depth-first from the root, children in URDF order: a moving joint starts a body, a fixed
    // joint merges its child link into the body (or the base) it hangs from.
    let mut tree = Tree {
        bodies: Vec::new(),
        carried: Vec::new(),
        tip: Tip {
            link: root.clone(),
            body: None,
            placement: Placement::identity(),
        },
        visited: 1,
    };
    let mut stack: Vec<(usize, Option<usize>, Placement)> = Vec::new();
    let push_children = |stack: &mut Vec<_>, link: &str, body, at: Placement| {
        for &k in children
            .get(link)
            .map(Vec::as_slice)
            .unwrap_or_default()
            .iter()
            .rev()
        {
            stack.push((k, body, at));
        }
    };
    push_children(&mut stack, &root, None, Placement::identity());
    while let Some((k, body, at)) = stack.pop() {
        let j = &joints[k];
        let frame = at.compose(&j.origin);
        let child = &links[j.child.as_str()];
        tree.visited += 1;
        let (body, at) = match j.kind {
            Some(kind) => {
                tree.bodies.push(Body {
                    parent: body,
                    joint: r.moving(j, kind, frame)?,
                    inertia: child.inertia,
                });
                tree.carried.push(vec![j.child.clone()]);
                (Some(tree.bodies.len() - 1), Placement::identity())
            }
            None => {
                if let Some(b) = body {
                    let merged = tree.bodies[b].inertia.add(&child.inertia.to_parent(&frame));
                    tree.bodies[b].inertia = merged;
                    tree.carried[b].push(j.child.clone());
                }
                (body, frame)
            }
        };
        tree.tip = Tip {
            link: j.child.clone(),
            body,
            placement: at,
        };
        push_children(&mut stack, &j.child, body, at);
    }
    if tree.visited != link_order.len() {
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
    if tree.bodies.is_empty() {
        return Err(r.err(
            robot,
            "the robot has no moving joint (revolute, continuous or prismatic)",
        ));
    }
    for (b, carried) in tree.carried.iter().enumerate() {
        check_body(&r, &links, &tree.bodies[b], carried)?;
    }
    let model = Model::new(robot_name, tree.bodies, tree.tip);
    check_inertia_about_axes(&model, &r, &joints)?;
    Ok(Urdf {
        model,
        warnings: r.warnings.into_inner(),
    })
}

/// The bodies found so far in the depth-first walk.
struct Tree {
    bodies: Vec<Body>,
    /// The links each body carries: the moving joint's child first, then the links fixed to it.
    carried: Vec<Vec<String>>,
    tip: Tip,
    visited: usize,
}

/// The inertia of a moving body (its link and every link fixed to it) must be physical: about the
/// centre of mass, positive semi-definite and satisfying the triangle inequality.
fn check_body(
    r: &Reader,
    links: &HashMap<String, LinkInfo>,
    body: &Body,
    carried: &[String],
) -> Result<(), UrdfError> {
    let inertia = &body.inertia;
    let tensor = if inertia.mass > 0.0 {
        inertia.inertia_com()
    } else {
        inertia.io
    };
    let eig = SymmetricEigen::new(tensor).eigenvalues;
    let mut p = [eig[0], eig[1], eig[2]];
    p.sort_by(f64::total_cmp);
    let tol = 1e-9 * p[2].abs().max(f64::MIN_POSITIVE);
    let broken = if p[0] < -tol {
        Some("be positive semi-definite")
    } else if p[0] + p[1] < p[2] - tol {
        Some("satisfy the triangle inequality (the two smallest must sum to at least the largest)")
    } else {
        None
    };
    let Some(rule) = broken else {
        return Ok(());
    };
    let link = &links[carried[0].as_str()];
    let node = link
        .node
        .children()
        .find(|c| c.is_element() && c.tag_name().name() == "inertial")
        .and_then(|i| {
            i.children()
                .find(|c| c.is_element() && c.tag_name().name() == "inertia")
        })
        .unwrap_or(link.node);
    let others = if carried.len() > 1 {
        format!(" with the links fixed to it ({})", carried[1..].join(", "))
    } else {
        String::new()
    };
    Err(r.err(
        node,
        format!(
            "the body that joint \"{}\" moves (link \"{}\"{others}) has a non-physical inertia: \
             principal moments about its centre of mass {:.6e}, {:.6e}, {:.6e} (kg m^2) must \
             {rule}",
            body.joint.name, carried[0], p[0], p[1], p[2]
        ),
    ))
}

/// Every joint must move some inertia along its motion that the joints beyond it, left free, do
/// not take away (else the mass matrix is singular): the first vanishing pivot of the
/// factorisation of `M` at the middle posture names the joint.
fn check_inertia_about_axes(
    model: &Model,
    r: &Reader,
    joints: &[JointInfo],
) -> Result<(), UrdfError> {
    let mut data = Data::new(model);
    crba(model, &mut data, &model.middle_posture());
    let scale = data.mass.diagonal().amax().max(f64::MIN_POSITIVE);
    data.chol.copy_from(&data.mass);
    cholesky::factorize(model, &mut data.chol);
    let Some(j) = cholesky::first_small_pivot(&data.chol, 1e-12 * scale) else {
        return Ok(());
    };
    let joint = model.joint(j);
    let node = joints
        .iter()
        .find(|info| info.name == joint.name)
        .map_or(r.doc.root_element(), |info| info.node);
    let along = if joint.is_prismatic() {
        "no mass along its axis"
    } else {
        "no inertia about its axis"
    };
    Err(r.err(
        node,
        format!("the bodies this joint moves have {along} (add an <inertial>)"),
    ))
}
