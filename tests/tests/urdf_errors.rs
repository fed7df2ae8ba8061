//! The URDF loader rejects what a serial-chain model cannot represent, naming the joint or link.

use std::path::PathBuf;

use toptrack_tools::urdf::{self, UrdfError};

const INERTIAL: &str = r#"<inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;
const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="10" velocity="1"/>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{INERTIAL}</link>"#)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
           <axis xyz="0 0 1"/>{LIMIT}{extra}</joint>"#
    )
}

/// Writes `body` as a URDF into a per-test temporary directory and loads it.
fn load(test: &str, body: &str) -> Result<urdf::UrdfChain, UrdfError> {
    let dir = std::env::temp_dir().join(format!("toptrack-urdf-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path: PathBuf = dir.join("robot.urdf");
    std::fs::write(&path, format!(r#"<robot name="{test}">{body}</robot>"#)).expect("write");
    let result = urdf::load_file(&path);
    std::fs::remove_dir_all(&dir).expect("clean up");
    result
}

fn expect_err(test: &str, body: &str, names: &[&str]) -> UrdfError {
    let err = load(test, body).expect_err("must be rejected");
    let msg = err.to_string();
    for name in names {
        assert!(
            msg.contains(&format!("'{name}'")),
            "{test}: message {msg:?} does not name {name}"
        );
    }
    err
}

#[test]
fn branching_chain_names_the_link_and_both_joints() {
    let body = [
        r#"<link name="base"/>"#.to_owned(),
        link("torso"),
        link("left"),
        link("right"),
        joint("waist", "revolute", "base", "torso", ""),
        joint("left_shoulder", "revolute", "torso", "left", ""),
        joint("right_shoulder", "revolute", "torso", "right", ""),
    ]
    .concat();
    let err = expect_err(
        "branch",
        &body,
        &["torso", "left_shoulder", "right_shoulder"],
    );
    assert!(matches!(err, UrdfError::Branch { .. }));
}

#[test]
fn fixed_side_branches_are_merged_not_rejected() {
    let body = [
        r#"<link name="base"/><link name="camera"/>"#.to_owned(),
        link("arm"),
        link("sensor"),
        joint("j1", "revolute", "base", "arm", ""),
        joint("camera_mount", "fixed", "base", "camera", ""),
        joint("sensor_mount", "fixed", "arm", "sensor", ""),
    ]
    .concat();
    let chain = load("fixed_side_branch", &body).expect("valid");
    assert_eq!(chain.joint_names, ["j1"]);
    assert_eq!(chain.segments[0].inertia.mass, 2.0);
}

#[test]
fn mimic_joint_is_named() {
    let body = [
        r#"<link name="base"/>"#.to_owned(),
        link("a"),
        link("b"),
        joint("j1", "revolute", "base", "a", ""),
        joint(
            "finger",
            "revolute",
            "a",
            "b",
            r#"<mimic joint="j1" multiplier="1"/>"#,
        ),
    ]
    .concat();
    let err = expect_err("mimic", &body, &["finger"]);
    assert!(matches!(err, UrdfError::Mimic { .. }));
}

#[test]
fn moving_link_without_inertial_names_link_and_joint() {
    let body = [
        r#"<link name="base"/><link name="ghost"/>"#.to_owned(),
        link("a"),
        joint("j1", "revolute", "base", "a", ""),
        joint("j2", "revolute", "a", "ghost", ""),
    ]
    .concat();
    let err = expect_err("missing_inertial", &body, &["ghost", "j2"]);
    assert!(matches!(err, UrdfError::MissingInertial { .. }));
}

#[test]
fn floating_and_planar_joints_are_named() {
    for kind in ["floating", "planar", "spherical"] {
        let body = [
            r#"<link name="world"/>"#.to_owned(),
            link("base"),
            link("a"),
            joint("free_base", kind, "world", "base", ""),
            joint("j1", "revolute", "base", "a", ""),
        ]
        .concat();
        let err = expect_err(kind, &body, &["free_base"]);
        assert!(err.to_string().contains(kind));
    }
}

#[test]
fn revolute_joint_without_limit_is_named() {
    let body = [
        r#"<link name="base"/>"#.to_owned(),
        link("a"),
        r#"<joint name="unlimited" type="revolute"><parent link="base"/><child link="a"/></joint>"#
            .to_owned(),
    ]
    .concat();
    let err = expect_err("no_limit", &body, &["unlimited"]);
    assert!(matches!(err, UrdfError::MissingLimits { .. }));
}

#[test]
fn structural_errors_name_what_is_wrong() {
    let unknown = [
        r#"<link name="base"/>"#.to_owned(),
        joint("j1", "revolute", "base", "nowhere", ""),
    ]
    .concat();
    expect_err("unknown_link", &unknown, &["j1", "nowhere"]);

    let two_roots = [
        r#"<link name="base"/><link name="island"/>"#.to_owned(),
        link("a"),
        joint("j1", "revolute", "base", "a", ""),
    ]
    .concat();
    let err = load("two_roots", &two_roots).expect_err("disconnected");
    assert!(err.to_string().contains("island"));

    let zero_axis = [
        r#"<link name="base"/>"#.to_owned(),
        link("a"),
        r#"<joint name="bad_axis" type="continuous"><parent link="base"/><child link="a"/>
           <axis xyz="0 0 0"/></joint>"#
            .to_owned(),
    ]
    .concat();
    let chain = load("zero_axis", &zero_axis).expect("parses");
    let err = chain.robot::<1>([0.0, 0.0, -9.81]).expect_err("zero axis");
    assert!(err.to_string().contains("'bad_axis'"), "{err}");
    assert!(matches!(
        chain.robot::<2>([0.0; 3]),
        Err(UrdfError::DofMismatch {
            expected: 2,
            found: 1
        })
    ));
}

#[test]
fn unreadable_file_names_the_path() {
    let err =
        urdf::load_file(std::path::Path::new("/nonexistent/robot.urdf")).expect_err("no file");
    assert!(err.to_string().contains("/nonexistent/robot.urdf"));
}
