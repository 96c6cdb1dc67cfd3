//! Bad URDFs: every rejection names the file, the element's line, the element and the rule.

use sim_plant::urdf;
use sim_plant::urdf::UrdfError;

const LINK: &str = r#"<link name="a"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>"#;

/// A valid two-link robot with `joint` (lines 3..) between links `a` and `b`.
fn robot_with(joint: &str, extra: &str) -> String {
    format!(
        "<robot name=\"r\">\n<link name=\"base\"/>\n{}\n{}\n{joint}\n{extra}\n</robot>\n",
        LINK,
        LINK.replace("\"a\"", "\"b\"")
    )
}

fn revolute(name: &str, parent: &str, child: &str, inner: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/>{inner}</joint>"
    )
}

const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="10" velocity="2"/>"#;

fn good() -> String {
    robot_with(
        &revolute("j1", "base", "a", LIMIT),
        &revolute("j2", "a", "b", LIMIT),
    )
}

fn expect(xml: &str, line: u32, element: &str, rule: &str) {
    match urdf::parse(xml, "bad.urdf") {
        Ok(_) => panic!("accepted:\n{xml}"),
        Err(e) => {
            let text = e.to_string();
            assert!(
                text.starts_with(&format!("bad.urdf:{line}:")),
                "line {line} expected in `{text}`"
            );
            assert!(
                text.contains(element),
                "element `{element}` expected in `{text}`"
            );
            assert!(text.contains(rule), "rule `{rule}` expected in `{text}`");
        }
    }
}

#[test]
fn the_good_robot_is_accepted() {
    let model = urdf::parse(&good(), "good.urdf").unwrap();
    assert_eq!(model.joint_names(), ["j1", "j2"]);
}

#[test]
fn malformed_xml_gives_line_and_column() {
    let err = urdf::parse("<robot>\n<link name=\"a\">\n</robot>", "bad.urdf").unwrap_err();
    assert!(matches!(err, UrdfError::Xml { line: 3, .. }), "{err}");
    assert!(err.to_string().starts_with("bad.urdf:3:"));
    expect("<model/>", 1, "<model>", "the root element must be <robot>");
}

#[test]
fn unsupported_joints_are_named() {
    for (kind, why) in [
        ("floating", "the base is fixed to the world"),
        ("planar", "two prismatic joints and a revolute joint"),
        ("ball", "revolute, continuous, prismatic, fixed"),
    ] {
        let xml = good().replace(
            "name=\"j2\" type=\"revolute\"",
            &format!("name=\"j2\" type=\"{kind}\""),
        );
        expect(
            &xml,
            6,
            "<joint name=\"j2\">",
            &format!("joint type \"{kind}\" is not supported"),
        );
        expect(&xml, 6, "<joint name=\"j2\">", why);
    }
    let xml = good().replace(
        "<child link=\"b\"/>",
        "<child link=\"b\"/><mimic joint=\"j1\"/>",
    );
    expect(
        &xml,
        6,
        "<mimic> of <joint name=\"j2\">",
        "mimic joints are not supported: joint \"j2\" would follow \"j1\"",
    );
}

#[test]
fn topology_errors_are_named() {
    // A closed loop: b is the child of two joints.
    let xml = robot_with(
        &revolute("j1", "base", "a", LIMIT),
        &(revolute("j2", "a", "b", LIMIT) + "\n" + &revolute("j3", "base", "b", LIMIT)),
    );
    expect(
        &xml,
        7,
        "<joint name=\"j3\">",
        "link \"b\" is already the child of joint \"j2\": closed loops",
    );
    // Several roots: b is not attached.
    let xml = robot_with(&revolute("j1", "base", "a", LIMIT), "");
    expect(
        &xml,
        4,
        "<link name=\"b\">",
        "several root links (\"base\", \"b\")",
    );
    // Undefined links, self loops, duplicates.
    let xml = robot_with(
        &revolute("j1", "base", "a", LIMIT),
        &revolute("j2", "a", "z", LIMIT),
    );
    expect(
        &xml,
        6,
        "<joint name=\"j2\">",
        "child link \"z\" is not defined",
    );
    let xml = robot_with(
        &revolute("j1", "base", "a", LIMIT),
        &revolute("j1", "a", "b", LIMIT),
    );
    expect(
        &xml,
        6,
        "<joint name=\"j1\">",
        "duplicate joint name \"j1\"",
    );
    let xml = good().replace("<link name=\"b\">", "<link name=\"a\">");
    expect(&xml, 4, "<link name=\"a\">", "duplicate link name \"a\"");
    // A cycle detached from the root.
    let xml = robot_with(
        &revolute("j1", "a", "b", LIMIT),
        &revolute("j2", "b", "a", LIMIT),
    );
    expect(
        &xml,
        3,
        "<link name=\"a\">",
        "this link is not connected to the root (closed loop)",
    );
    // Only fixed joints.
    let fixed =
        "<joint name=\"f\" type=\"fixed\"><parent link=\"base\"/><child link=\"a\"/></joint>";
    let xml = robot_with(
        fixed,
        "<joint name=\"g\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>",
    );
    expect(
        &xml,
        1,
        "<robot name=\"r\">",
        "the robot has no moving joint",
    );
}

#[test]
fn non_physical_inertia_is_named() {
    let set = |inertial: &str| {
        good().replacen(
            r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial>"#,
            inertial,
            2,
        )
    };
    expect(
        &set(r#"<inertial><mass value="-2"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial>"#),
        3,
        "<mass> of <link name=\"a\">",
        "mass must be >= 0, got -2",
    );
    expect(
        &set(r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="-0.1"/></inertial>"#),
        3,
        "<inertia> of <link name=\"a\">",
        "the body that joint \"j1\" moves (link \"a\") has a non-physical inertia",
    );
    expect(
        &set(r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="-0.1"/></inertial>"#),
        3,
        "<inertia>",
        "must be positive semi-definite",
    );
    expect(
        &set(
            r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0.2"/></inertial>"#,
        ),
        3,
        "<inertia>",
        "positive semi-definite",
    );
    expect(
        &set(r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.5"/></inertial>"#),
        3,
        "<inertia>",
        "the triangle inequality",
    );
    expect(
        &set(r#"<inertial><mass value="1"/></inertial>"#),
        3,
        "<inertial> of <link name=\"a\">",
        "missing <inertia>",
    );
    expect(
        &set(r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="x" izz="0.1"/></inertial>"#),
        3,
        "<inertia>",
        "attribute `iyy` must be a finite number, got \"x\"",
    );
    // A massless moving body: nothing for the joint to move.
    let xml = good().replace(r#"<link name="b"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>"#, r#"<link name="b"/>"#);
    expect(&xml, 6, "<joint name=\"j2\">", "no inertia about its axis");
}

#[test]
fn the_joint_that_moves_nothing_the_free_joints_beyond_it_do_not_is_named() {
    // j2 turns about j1's axis with nothing between them (link a is massless): with j2 free, j1
    // moves no inertia (a singular mass matrix); j3, after them, is sound.
    let body = |name: &str| {
        format!(
            r#"<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>"#
        )
    };
    let joint = |name: &str, parent: &str, child: &str, axis: &str| {
        revolute(
            name,
            parent,
            child,
            &format!(r#"<origin xyz="0 0 0.2"/><axis xyz="{axis}"/>{LIMIT}"#),
        )
    };
    let xml = format!(
        "<robot name=\"r\">\n<link name=\"base\"/>\n<link name=\"a\"/>\n{}\n{}\n{}\n{}\n{}\n</robot>\n",
        body("b"),
        body("c"),
        joint("j1", "base", "a", "0 0 1"),
        joint("j2", "a", "b", "0 0 1"),
        joint("j3", "b", "c", "0 1 0"),
    );
    expect(&xml, 6, "<joint name=\"j1\">", "no inertia about its axis");
    let sound = xml.replace(
        r#"<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
<joint name="j3""#,
        r#"<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
<joint name="j3""#,
    );
    assert_ne!(sound, xml);
    let model = urdf::parse(&sound, "sound.urdf").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(model.joint_names(), ["j1", "j2", "j3"]);
}

#[test]
fn bad_joint_parameters_are_named() {
    let j2 = |inner: &str| {
        robot_with(
            &revolute("j1", "base", "a", LIMIT),
            &revolute("j2", "a", "b", inner),
        )
    };
    expect(
        &j2(r#"<limit lower="1" upper="-1" effort="10" velocity="2"/>"#),
        6,
        "<limit> of <joint name=\"j2\">",
        "lower (1) must not exceed upper (-1)",
    );
    expect(
        &j2(r#"<limit lower="-1" upper="1" effort="10" velocity="-2"/>"#),
        6,
        "<limit>",
        "velocity must be >= 0, got -2",
    );
    expect(
        &j2(r#"<limit lower="-1" upper="1" effort="-10" velocity="2"/>"#),
        6,
        "<limit>",
        "effort must be >= 0, got -10",
    );
    expect(
        &j2(r#"<limit lower="-1" upper="inf" effort="10" velocity="2"/>"#),
        6,
        "<limit>",
        "attribute `upper` must be a finite number",
    );
    let with_axis = |axis: &str| j2(&format!("<axis xyz=\"{axis}\"/>{LIMIT}"));
    expect(
        &with_axis("0 0 0"),
        6,
        "<axis> of <joint name=\"j2\">",
        "axis must not be zero",
    );
    expect(
        &with_axis("1 0"),
        6,
        "<axis>",
        "attribute `xyz` must be three finite numbers",
    );
    expect(
        &j2(&format!("{LIMIT}<dynamics damping=\"-1\"/>")),
        6,
        "<dynamics>",
        "damping and friction must be >= 0",
    );
    expect(
        &j2(&format!("<origin rpy=\"0 nan 0\"/>{LIMIT}")),
        6,
        "<origin>",
        "attribute `rpy` must be three finite numbers",
    );
    expect(
        &j2(&format!("{LIMIT}{LIMIT}")),
        6,
        "<limit>",
        "a second <limit>",
    );
}

#[test]
fn a_missing_file_is_named() {
    let err = urdf::from_file(std::path::Path::new("/nonexistent/robot.urdf")).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("/nonexistent/robot.urdf: cannot read"),
        "{err}"
    );
}

/// A sensor frame fixed to a moving body: massless, or with all-zero inertia.
fn with_frame(inertial: &str) -> String {
    good().replace(
        "\n</robot>",
        &format!(
            "<link name=\"sensor\">{inertial}</link>\n<joint name=\"mount\" type=\"fixed\"><origin xyz=\"0.1 0 0\"/><parent link=\"b\"/><child link=\"sensor\"/></joint>\n</robot>"
        ),
    )
}

#[test]
fn massless_and_zero_inertia_links_are_frames_merged_into_their_body() {
    let plain = urdf::parse(&good(), "good.urdf").unwrap();
    for inertial in [
        "",
        r#"<inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0"/></inertial>"#,
    ] {
        let xml = with_frame(inertial);
        let model = urdf::parse(&xml, "frame.urdf").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(model.joint_names(), plain.joint_names());
        assert_eq!(model.body_inertia(1), plain.body_inertia(1), "{inertial}");
        // The frame is the tip, 0.1 m along b's x axis.
        assert_eq!(model.tip_link(), "sensor");
        assert_eq!(model.tip_placement().translation.x, 0.1);
    }
    // A point mass (all-zero inertia about its centre, mass > 0) is physical: merged, it adds
    // m d^2 about the axes through the mount.
    let xml =
        with_frame(r#"<inertial><mass value="0.5"/><inertia ixx="0" iyy="0" izz="0"/></inertial>"#);
    let model = urdf::parse(&xml, "point.urdf").unwrap_or_else(|e| panic!("{e}"));
    let (got, plain_b) = (model.body_inertia(1), plain.body_inertia(1));
    assert_eq!(got.mass, plain_b.mass + 0.5);
    assert!((got.io[(2, 2)] - (plain_b.io[(2, 2)] + 0.5 * 0.01)).abs() < 1e-15);
}

#[test]
fn inertia_is_checked_for_the_body_a_joint_moves_not_per_link() {
    // Link b alone breaks the triangle inequality (a thin disc's moments the wrong way round);
    // with a 1 kg point mass fixed 0.5 m along its z axis the body is physical and accepted.
    let bad_b = r#"<link name="b"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.05"/></inertial></link>"#;
    let xml = good().replace(
        r#"<link name="b"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>"#,
        bad_b,
    );
    expect(
        &xml,
        4,
        "<inertia> of <link name=\"b\">",
        "the body that joint \"j2\" moves (link \"b\") has a non-physical inertia",
    );
    let merged = xml.replace(
        "\n</robot>",
        "<link name=\"weight\"><inertial><mass value=\"1\"/><inertia ixx=\"0\" iyy=\"0\" izz=\"0\"/></inertial></link>\n<joint name=\"w\" type=\"fixed\"><origin xyz=\"0 0 0.5\"/><parent link=\"b\"/><child link=\"weight\"/></joint>\n</robot>",
    );
    urdf::parse(&merged, "merged.urdf").unwrap_or_else(|e| panic!("{e}"));
    // The same body made non-physical by a link fixed to it is named with that link.
    let negative = xml.replace(bad_b, r#"<link name="b"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial></link>"#).replace(
        "\n</robot>",
        "<link name=\"plate\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"-0.3\"/></inertial></link>\n<joint name=\"p\" type=\"fixed\"><parent link=\"b\"/><child link=\"plate\"/></joint>\n</robot>",
    );
    expect(
        &negative,
        4,
        "<link name=\"b\">",
        "(link \"b\" with the links fixed to it (plate)) has a non-physical inertia",
    );
}

#[test]
fn limits_left_out_or_at_zero_are_not_given_with_a_warning() {
    let j2 = |inner: &str| {
        robot_with(
            &revolute("j1", "base", "a", LIMIT),
            &revolute("j2", "a", "b", inner),
        )
    };
    let read = |xml: &str| urdf::read(xml, "lim.urdf").unwrap_or_else(|e| panic!("{e}"));
    let none = read(&j2(""));
    let limits = none.model.joint(1).limits;
    assert_eq!(limits, sim_plant::model::JointLimits::default());
    assert_eq!(none.warnings.len(), 1, "{:?}", none.warnings);
    assert_eq!(
        none.warnings[0].to_string(),
        "lim.urdf:6: <joint name=\"j2\">: no <limit>: position, velocity and effort limits not given"
    );
    let zeros = read(&j2(
        r#"<limit lower="0" upper="0" effort="0" velocity="0"/>"#,
    ));
    assert_eq!(
        zeros.model.joint(1).limits,
        sim_plant::model::JointLimits::default()
    );
    let text: Vec<String> = zeros.warnings.iter().map(|w| w.to_string()).collect();
    assert_eq!(text.len(), 3, "{text:?}");
    assert!(text[0].contains("no position limits"), "{text:?}");
    assert!(text[1].contains("no velocity limit"), "{text:?}");
    assert!(text[2].contains("no effort limit"), "{text:?}");
    // What needs complete limits asks for them, naming the joint and the limit.
    let err = zeros.model.complete_limits().unwrap_err();
    assert_eq!(
        (err.joint.as_str(), err.what),
        ("j2", sim_plant::model::LimitKind::Position)
    );
    assert!(
        err.to_string()
            .contains("joint \"j2\" has no position limit"),
        "{err}"
    );
    // The middle posture of a joint without a range is 0.
    assert_eq!(zeros.model.middle_posture(), [0.0, 0.0]);
    // Given limits give no warning.
    assert!(read(&good()).warnings.is_empty());
}

#[test]
fn continuous_and_prismatic_joints_and_trees_are_read() {
    use sim_plant::model::JointKind;
    // j2 continuous (its position limits, if written, are not limits), j3 prismatic, and a
    // second finger j4 out of link a: a tree, numbered depth-first in URDF order.
    let xml = format!(
        "<robot name=\"r\">\n<link name=\"base\"/>\n{}\n{}\n{}\n{}\n{}\n{}\n{}\n{}\n</robot>\n",
        LINK,
        LINK.replace("\"a\"", "\"b\""),
        LINK.replace("\"a\"", "\"c\""),
        LINK.replace("\"a\"", "\"d\""),
        revolute("j1", "base", "a", LIMIT),
        revolute("j4", "a", "d", LIMIT),
        revolute("j2", "a", "b", LIMIT).replace("revolute", "continuous"),
        revolute("j3", "b", "c", &format!("<axis xyz=\"0 0 2\"/>{LIMIT}"))
            .replace("revolute", "prismatic"),
    );
    let model = urdf::parse(&xml, "tree.urdf").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(model.joint_names(), ["j1", "j4", "j2", "j3"]);
    assert_eq!(model.parents(), [None, Some(0), Some(0), Some(2)]);
    let kinds: Vec<JointKind> = model.joints().iter().map(|j| j.kind).collect();
    assert_eq!(
        kinds,
        [
            JointKind::Revolute,
            JointKind::Revolute,
            JointKind::Continuous,
            JointKind::Prismatic
        ]
    );
    assert_eq!(model.joint(2).limits.position, None);
    assert_eq!(model.joint(3).axis, nalgebra::Vector3::z());
    assert_eq!(model.tip_link(), "c");
}
