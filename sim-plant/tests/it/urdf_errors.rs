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
    for kind in ["continuous", "prismatic", "floating", "planar"] {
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
    }
    let xml = good().replace(
        "<child link=\"b\"/>",
        "<child link=\"b\"/><mimic joint=\"j1\"/>",
    );
    expect(
        &xml,
        6,
        "<mimic> of <joint name=\"j2\">",
        "mimic joints are not supported",
    );
}

#[test]
fn topology_errors_are_named() {
    // A branch: two joints out of link a.
    let xml = robot_with(
        &revolute("j1", "base", "a", LIMIT),
        &(revolute("j2", "a", "b", LIMIT)
            + "\n<link name=\"c\"/>\n"
            + &revolute("j3", "a", "c", LIMIT)),
    );
    expect(
        &xml,
        8,
        "<joint name=\"j3\">",
        "link \"a\" already has child joint \"j2\": branches are not supported",
    );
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
        "the robot has no revolute joint",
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
        &set(r#"<inertial><mass value="0"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial>"#),
        3,
        "<mass> of <link name=\"a\">",
        "mass must be > 0, got 0",
    );
    expect(
        &set(r#"<inertial><mass value="-2"/><inertia ixx="0.1" iyy="0.1" izz="0.1"/></inertial>"#),
        3,
        "<mass>",
        "mass must be > 0, got -2",
    );
    expect(
        &set(r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="-0.1"/></inertial>"#),
        3,
        "<inertia> of <link name=\"a\">",
        "inertia must be positive definite",
    );
    expect(
        &set(
            r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0.2"/></inertial>"#,
        ),
        3,
        "<inertia>",
        "positive definite",
    );
    expect(
        &set(r#"<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.5"/></inertial>"#),
        3,
        "<inertia>",
        "break the triangle inequality",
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
fn the_first_joint_without_inertia_of_its_own_is_named() {
    // j2 turns about j1's axis with nothing between them: it moves nothing j1 does not (a
    // singular mass matrix); j3, after it, is sound.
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
    expect(&xml, 7, "<joint name=\"j2\">", "no inertia about its axis");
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
        &j2(""),
        6,
        "<joint name=\"j2\">",
        "a revolute joint needs <limit lower upper effort velocity>",
    );
    expect(
        &j2(r#"<limit lower="1" upper="-1" effort="10" velocity="2"/>"#),
        6,
        "<limit> of <joint name=\"j2\">",
        "lower (1) must not exceed upper (-1)",
    );
    expect(
        &j2(r#"<limit upper="1" effort="10" velocity="2"/>"#),
        6,
        "<limit>",
        "missing attribute `lower`",
    );
    expect(
        &j2(r#"<limit lower="-1" upper="1" effort="10" velocity="0"/>"#),
        6,
        "<limit>",
        "velocity must be > 0",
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
