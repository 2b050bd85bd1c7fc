//! Broken robot descriptions get an error that names the problem, never a panic.

mod common;

use common::{urdf_with, Rng};
use quadcore::model::default_robot::DEFAULT_ROBOT_URDF;
use quadcore::model::{model_from_urdf_str, ModelError, Quadruped};

fn err_of(text: &str) -> ModelError {
    match Quadruped::from_urdf_str(text) {
        Ok(_) => panic!("accepted an invalid robot"),
        Err(e) => e,
    }
}

/// The default robot's URDF with the first `from` replaced by `to`.
fn edited(from: &str, to: &str) -> String {
    DEFAULT_ROBOT_URDF.replacen(from, to, 1)
}

/// `text` is refused with an error of the kind `kind` accepts, naming `name`.
fn assert_refused(text: &str, kind: impl Fn(&ModelError) -> bool, name: &str) {
    let e = err_of(text);
    assert!(kind(&e), "{e}");
    assert!(e.to_string().contains(name), "{e}");
}

fn leg(name: &str, x: f64, y: f64) -> String {
    let link = |n: &str| {
        format!(
            r#"<link name="{n}"><inertial><origin xyz="0 0 -0.1"/><mass value="1"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#
        )
    };
    let joint = |n: &str, p: &str, c: &str, xyz: &str, axis: &str| {
        format!(
            r#"<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/>
            <origin xyz="{xyz}"/><axis xyz="{axis}"/><limit lower="-1" upper="1" effort="40" velocity="8"/></joint>"#
        )
    };
    [
        link(&format!("{name}_hip")),
        link(&format!("{name}_thigh")),
        link(&format!("{name}_shank")),
        joint(
            &format!("{name}_a"),
            "base",
            &format!("{name}_hip"),
            &format!("{x} {y} 0"),
            "1 0 0",
        ),
        joint(
            &format!("{name}_b"),
            &format!("{name}_hip"),
            &format!("{name}_thigh"),
            "0 0 0",
            "0 1 0",
        ),
        joint(
            &format!("{name}_c"),
            &format!("{name}_thigh"),
            &format!("{name}_shank"),
            "0 0 -0.2",
            "0 1 0",
        ),
    ]
    .join("\n")
}

#[test]
fn a_synthetic_quadruped_with_shuffled_names_is_found_by_geometry() {
    // Declared hind-right first, with names that say nothing about the leg.
    let body = [
        leg("d", -0.3, -0.1),
        leg("a", 0.3, 0.1),
        leg("c", -0.3, 0.1),
        leg("b", 0.3, -0.1),
    ]
    .join("\n");
    let robot = Quadruped::from_urdf_str(&urdf_with(&body)).expect("a quadruped");
    assert_eq!(robot.joint_names()[0], "a_a");
    assert_eq!(robot.joint_names()[3], "b_a");
    assert_eq!(robot.joint_names()[6], "c_a");
    assert_eq!(robot.joint_names()[9], "d_a");
    assert_eq!(robot.joint_names()[11], "d_c");
}

#[test]
fn malformed_xml_is_a_parse_error() {
    let e = err_of("<robot name=\"x\"><link name=\"base\">");
    assert!(matches!(e, ModelError::Parse(_)), "{e}");
    let e = err_of("this is not xml at all");
    assert!(matches!(e, ModelError::Parse(_)), "{e}");
}

#[test]
fn a_missing_inertial_on_a_moving_link_is_named() {
    let text = edited(
        "<link name=\"RF_THIGH\">\n    <inertial>",
        "<link name=\"RF_THIGH\">\n    <nothing>",
    );
    let text = text.replacen(
        "</inertial>\n    <visual>\n      <origin xyz=\"0 -0.050 -0.1425\"",
        "</nothing>\n    <visual>\n      <origin xyz=\"0 -0.050 -0.1425\"",
        1,
    );
    assert_refused(&text, |e| matches!(e, ModelError::Inertia(_)), "RF_THIGH");
}

#[test]
fn zero_and_negative_masses_are_refused() {
    // The hip link has nothing fixed to it, so its own zero mass leaves the body massless.
    let zero = edited("<mass value=\"2.0\"/>", "<mass value=\"0\"/>");
    let e = err_of(&zero);
    assert!(
        e.to_string().contains("LF_HIP") && e.to_string().contains("no mass"),
        "{e}"
    );
    // A massless shank still carries its foot: that body has mass and is fine.
    let shank = edited("<mass value=\"0.55\"/>", "<mass value=\"0\"/>");
    assert!(Quadruped::from_urdf_str(&shank).is_ok());
    let negative = edited("<mass value=\"2.2\"/>", "<mass value=\"-2.2\"/>");
    let e = err_of(&negative);
    assert!(e.to_string().contains("negative mass"), "{e}");
}

#[test]
fn reversed_ranges_and_negative_drive_limits_are_refused_by_joint() {
    let first = "<limit lower=\"-0.72\" upper=\"0.72\" effort=\"80\" velocity=\"8.5\"/>";
    assert!(DEFAULT_ROBOT_URDF.contains(first));
    let cases = [
        (
            "<limit lower=\"0.72\" upper=\"-0.72\" effort=\"80\" velocity=\"8.5\"/>",
            "lower limit (0.72) above its upper limit (-0.72)",
        ),
        (
            "<limit lower=\"-0.72\" upper=\"0.72\" effort=\"-80\" velocity=\"8.5\"/>",
            "negative effort limit (-80)",
        ),
        (
            "<limit lower=\"-0.72\" upper=\"0.72\" effort=\"80\" velocity=\"-8.5\"/>",
            "negative velocity limit (-8.5)",
        ),
    ];
    for (limit, message) in cases {
        let e = err_of(&edited(first, limit));
        assert!(matches!(e, ModelError::Structure(_)), "{e}");
        assert!(e.to_string().contains(message), "{e}");
        assert!(e.to_string().contains("joint 'LF_HAA'"), "{e}");
    }
    // An empty range (a joint held at one angle) is a valid, if odd, choice.
    let held = "<limit lower=\"0.1\" upper=\"0.1\" effort=\"80\" velocity=\"8.5\"/>";
    assert!(Quadruped::from_urdf_str(&edited(first, held)).is_ok());
}

#[test]
fn an_impossible_inertia_tensor_is_refused() {
    let text = urdf_with("").replace("ixx=\"0.1\"", "ixx=\"-1.0\"");
    let e = model_from_urdf_str(&text).expect_err("negative inertia");
    assert!(e.to_string().contains("positive semi-definite"), "{e}");
}

#[test]
fn loops_are_refused() {
    let body = [
        leg("a", 0.3, 0.1),
        r#"<joint name="closing" type="revolute"><parent link="a_shank"/><child link="a_hip"/>
           <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
            .to_string(),
    ]
    .join("\n");
    let e = err_of(&urdf_with(&body));
    assert!(e.to_string().contains("loop"), "{e}");
    let self_loop = urdf_with(
        r#"<joint name="s" type="fixed"><parent link="base"/><child link="base"/></joint>"#,
    );
    assert!(err_of(&self_loop).to_string().contains("loop"));
}

#[test]
fn a_three_legged_robot_is_not_a_quadruped() {
    let body = [leg("a", 0.3, 0.1), leg("b", 0.3, -0.1), leg("c", -0.3, 0.1)].join("\n");
    let e = err_of(&urdf_with(&body));
    assert!(matches!(e, ModelError::NotQuadruped(_)), "{e}");
    assert!(e.to_string().contains("found 3 chain(s)"), "{e}");
}

#[test]
fn two_legs_in_one_quadrant_are_refused() {
    let body = [
        leg("a", 0.3, 0.1),
        leg("b", 0.2, 0.15),
        leg("c", -0.3, 0.1),
        leg("d", -0.3, -0.1),
    ]
    .join("\n");
    let e = err_of(&urdf_with(&body));
    assert!(
        e.to_string().contains("not clearly") || e.to_string().contains("both"),
        "{e}"
    );
}

#[test]
fn nan_and_missing_links_are_named() {
    let nan = edited(
        "<origin xyz=\"0.300 0.100 0\"",
        "<origin xyz=\"NaN 0.100 0\"",
    );
    assert_refused(&nan, |e| matches!(e, ModelError::NonFinite(_)), "LF_HAA");
    let missing = edited("<child link=\"LF_HIP\"/>", "<child link=\"LF_HIPS\"/>");
    let e = err_of(&missing);
    assert!(e.to_string().contains("LF_HIPS"), "{e}");
}

#[test]
fn unsupported_joint_types_are_named() {
    let text = edited(
        "name=\"LF_KFE\" type=\"revolute\"",
        "name=\"LF_KFE\" type=\"planar\"",
    );
    let e = err_of(&text);
    assert!(
        e.to_string().contains("LF_KFE") && e.to_string().contains("Planar"),
        "{e}"
    );
}

/// Mutations of a real file (bit flips, cut and repeated lines, replaced numbers),
/// a bounded number of cases: the loader answers every one without panicking,
/// and whatever it accepts gives finite dynamics at the neutral state.
#[test]
fn fuzzed_urdfs_never_panic() {
    let lines: Vec<&str> = DEFAULT_ROBOT_URDF.lines().collect();
    let mut rng = Rng::new(2026);
    let numbers = ["0", "-1", "1e308", "-0", "nan", "inf", "1e-300", "3.5", ""];
    let mut accepted = 0;
    for case in 0..1500 {
        let mut text: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        for _ in 0..1 + rng.below(3) {
            let i = rng.below(text.len());
            match rng.below(5) {
                0 => {
                    text.remove(i);
                }
                1 => {
                    let l = text[i].clone();
                    text.insert(i, l);
                }
                2 => {
                    let mut bytes = text[i].clone().into_bytes();
                    if !bytes.is_empty() {
                        let j = rng.below(bytes.len());
                        bytes[j] ^= 1 << rng.below(7);
                    }
                    text[i] = String::from_utf8_lossy(&bytes).into_owned();
                }
                3 => {
                    let n = numbers[rng.below(numbers.len())];
                    text[i] = text[i].replacen("0.", n, 1);
                }
                _ => {
                    let j = rng.below(text.len());
                    text.swap(i, j);
                }
            }
        }
        let mutated = text.join("\n");
        let result = std::panic::catch_unwind(|| Quadruped::from_urdf_str(&mutated));
        let Ok(result) = result else {
            panic!("case {case} panicked on:\n{mutated}");
        };
        if let Ok(robot) = result {
            accepted += 1;
            let model = &robot.model;
            let mut data = quadcore::model::Data::new(model);
            let q = quadcore::model::config::neutral(model);
            let h = quadcore::model::nonlinear_effects(
                model,
                &mut data,
                q.as_slice(),
                &vec![0.0; model.nv()],
            );
            assert!(
                h.iter().all(|x| x.is_finite())
                    || mutated.contains("1e308")
                    || mutated.contains("inf"),
                "case {case}: non-finite h"
            );
        }
    }
    // Many mutations hit comments or whitespace; some must survive, else the test tests nothing.
    assert!(accepted > 50, "only {accepted} mutated files were accepted");
}

/// The generic standing pose puts every foot below its zero-joint position at
/// the asked depth, inside the joint limits, on the default robot.
#[test]
fn nominal_stance_reaches_its_targets() {
    use quadcore::model::{forward_kinematics, point_position, Data};
    let robot = quadcore::model::default_robot::default_robot();
    let joints = robot.nominal_stance(0.85).expect("reachable");
    let model = &robot.model;
    let mut data = Data::new(model);
    let mut q = quadcore::model::config::neutral(model);
    forward_kinematics(model, &mut data, q.as_slice());
    let zero: Vec<_> = robot
        .legs
        .iter()
        .map(|l| point_position(&data, l.foot_body, &l.foot_offset))
        .collect();
    q.as_mut_slice()[7..].copy_from_slice(&joints);
    forward_kinematics(model, &mut data, q.as_slice());
    for (k, leg) in robot.legs.iter().enumerate() {
        let p = point_position(&data, leg.foot_body, &leg.foot_offset);
        assert!((p.x - zero[k].x).abs() < 1e-6 && (p.y - zero[k].y).abs() < 1e-6);
        let depth = leg.hip_in_base.z - zero[k].z;
        assert!((leg.hip_in_base.z - p.z - 0.85 * depth).abs() < 1e-6);
        for &b in &leg.bodies {
            let l = &model.bodies[b].limits;
            assert!(q[7 + b - 1] >= l.lower - 1e-9 && q[7 + b - 1] <= l.upper + 1e-9);
        }
        // Knees bent, front knees back: the front KFE is negative here.
        if leg.id.is_front() {
            assert!(joints[3 * k + 2] < -0.1, "{joints:?}");
        }
    }
}
