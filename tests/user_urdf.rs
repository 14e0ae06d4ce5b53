//! A user's URDF in the ROS package layout loads: `package://` mesh URIs, COLLADA visuals and
//! STL collisions, rpy joint origins, empty frames (tool0) that rapier merges away. The robot is
//! a UR5-class arm written here from the published UR5 kinematics and link masses.

mod common;

use rand::{Rng, SeedableRng};
use simrig::world::World;
use std::path::Path;

/// A COLLADA cube of half-size `h` (what a CAD exporter writes, minus the decoration).
fn dae_cube(h: f64) -> String {
    let v: Vec<String> = (0..8)
        .map(|i| {
            format!(
                "{} {} {}",
                if i & 4 != 0 { h } else { -h },
                if i & 2 != 0 { h } else { -h },
                if i & 1 != 0 { h } else { -h }
            )
        })
        .collect();
    let tris = "0 1 3 0 3 2 4 6 7 4 7 5 0 4 5 0 5 1 2 3 7 2 7 6 0 2 6 0 6 4 1 5 7 1 7 3";
    format!(
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="cube" name="cube"><mesh>
      <source id="cube-pos"><float_array id="cube-pos-array" count="24">{}</float_array>
        <technique_common><accessor source="#cube-pos-array" count="8" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common></source>
      <vertices id="cube-vtx"><input semantic="POSITION" source="#cube-pos"/></vertices>
      <triangles count="12"><input semantic="VERTEX" source="#cube-vtx" offset="0"/><p>{tris}</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes><visual_scene id="scene"><node id="n"><instance_geometry url="#cube"/></node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##,
        v.join(" ")
    )
}

fn stl_cube(h: f32) -> Vec<u8> {
    let cube = simrig::assets::TriMeshData::cuboid([h as f64; 3]);
    let mut out = vec![0u8; 80];
    out.extend((cube.triangles.len() as u32).to_le_bytes());
    for t in &cube.triangles {
        out.extend([0f32; 3].iter().flat_map(|f| f.to_le_bytes()));
        for &i in t {
            let p = cube.vertices[i as usize];
            out.extend(
                [p.x, p.y, p.z]
                    .iter()
                    .flat_map(|&c| (c as f32).to_le_bytes()),
            );
        }
        out.extend([0u8; 2]);
    }
    out
}

const LINKS: [(&str, f64); 7] = [
    ("base_link_inertia", 4.0),
    ("shoulder_link", 3.7),
    ("upper_arm_link", 8.393),
    ("forearm_link", 2.275),
    ("wrist_1_link", 1.219),
    ("wrist_2_link", 1.219),
    ("wrist_3_link", 0.1879),
];

fn write_ur5(pkg: &Path) -> std::path::PathBuf {
    for sub in ["urdf", "meshes/ur5/visual", "meshes/ur5/collision"] {
        std::fs::create_dir_all(pkg.join(sub)).expect("mkdir");
    }
    let mut links = String::from("  <link name=\"base_link\"/>\n");
    for (name, mass) in LINKS {
        std::fs::write(
            pkg.join(format!("meshes/ur5/visual/{name}.dae")),
            dae_cube(0.04),
        )
        .expect("dae");
        std::fs::write(
            pkg.join(format!("meshes/ur5/collision/{name}.stl")),
            stl_cube(0.03),
        )
        .expect("stl");
        links += &format!(
            r#"  <link name="{name}">
    <visual><geometry><mesh filename="package://ur_description/meshes/ur5/visual/{name}.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://ur_description/meshes/ur5/collision/{name}.stl"/></geometry></collision>
    <inertial><mass value="{mass}"/><origin xyz="0 0 0.02"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
"#
        );
    }
    links += "  <link name=\"flange\"/>\n  <link name=\"tool0\"/>\n";
    let pi2 = std::f64::consts::FRAC_PI_2;
    // UR5 kinematics: d1 0.089159, a2 -0.425, a3 -0.39225, d4 0.10915, d5 0.09465, d6 0.0823.
    let joints = [
        (
            "base_inertia_joint",
            "fixed",
            "base_link",
            "base_link_inertia",
            "0 0 0",
            format!("0 0 {}", std::f64::consts::PI),
            "",
        ),
        (
            "shoulder_pan_joint",
            "revolute",
            "base_link_inertia",
            "shoulder_link",
            "0 0 0.089159",
            "0 0 0".to_string(),
            "6.2832",
        ),
        (
            "shoulder_lift_joint",
            "revolute",
            "shoulder_link",
            "upper_arm_link",
            "0 0 0",
            format!("{pi2} 0 0"),
            "6.2832",
        ),
        (
            "elbow_joint",
            "revolute",
            "upper_arm_link",
            "forearm_link",
            "-0.425 0 0",
            "0 0 0".to_string(),
            "3.1416",
        ),
        (
            "wrist_1_joint",
            "revolute",
            "forearm_link",
            "wrist_1_link",
            "-0.39225 0 0.10915",
            "0 0 0".to_string(),
            "6.2832",
        ),
        (
            "wrist_2_joint",
            "revolute",
            "wrist_1_link",
            "wrist_2_link",
            "0 -0.09465 0",
            format!("{pi2} 0 0"),
            "6.2832",
        ),
        (
            "wrist_3_joint",
            "continuous",
            "wrist_2_link",
            "wrist_3_link",
            "0 0.0823 0",
            format!("{} 0 0", -pi2),
            "",
        ),
        (
            "flange_joint",
            "fixed",
            "wrist_3_link",
            "flange",
            "0 0 0",
            format!("0 {} {}", -pi2, -pi2),
            "",
        ),
        (
            "tool0_joint",
            "fixed",
            "flange",
            "tool0",
            "0 0 0",
            format!("{pi2} 0 {pi2}"),
            "",
        ),
    ];
    let mut jx = String::new();
    for (name, kind, parent, child, xyz, rpy, lim) in joints {
        jx += &format!(
            "  <joint name=\"{name}\" type=\"{kind}\">\n    <parent link=\"{parent}\"/><child link=\"{child}\"/>\n    <origin xyz=\"{xyz}\" rpy=\"{rpy}\"/>\n"
        );
        if kind != "fixed" {
            let effort = if name.starts_with("wrist") { 28 } else { 150 };
            jx += &format!(
                "    <axis xyz=\"0 0 1\"/>\n    <limit lower=\"-{0}\" upper=\"{0}\" effort=\"{effort}\" velocity=\"3.14\"/>\n",
                if lim.is_empty() { "0" } else { lim }
            );
        }
        jx += "  </joint>\n";
    }
    let urdf = pkg.join("urdf/ur5.urdf");
    std::fs::write(
        &urdf,
        format!("<?xml version=\"1.0\"?>\n<robot name=\"ur5\">\n{links}{jx}</robot>\n"),
    )
    .expect("urdf");
    urdf
}

#[test]
fn a_ur5_in_the_ros_layout_loads_and_matches_its_kinematics() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let urdf = write_ur5(&dir.path().join("ur_description"));
    let text = common::default_text_with(
        "../sim/robots/simrig_arm/simrig_arm.urdf",
        &urdf.to_string_lossy(),
    );
    let text = text.replace("../sim/", &format!("{}/sim/", common::root().display()));
    // No gripper on this arm: drop the gripper block and the button presses.
    let start = text.find("  gripper:").expect("gripper block");
    let end = text[start..].find("  control:").expect("control") + start;
    let text = format!("{}{}", &text[..start], &text[end..])
        .replace(", gripper: close", "")
        .replace(", gripper: open", "");
    let text = text.replace("ee_link: tcp", "ee_link: tool0").replace(
        "home: [0.0, 0.267, 1.836, 0.0, 1.039, 0.0]",
        "home: [0.0, -1.2, 1.5, -1.87, -1.57, 0.0]",
    );
    let scenario = common::scenario_from_text(dir.path(), "ur5.yaml", &text)?;
    let mut world = World::from_scenario(&scenario)?;
    assert_eq!(
        world.robot.arm_joint_names(),
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ]
    );
    let model = world.robot.model.clone();
    let joints = world.robot.arm_model_joints();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..10 {
        let q: Vec<f64> = (0..6).map(|_| rng.random_range(-2.5..2.5)).collect();
        world.set_joint_positions(&q, None);
        let fk = model.link_pose(world.robot.ee_link, &joints, &q);
        let err = (world.ee_pose().translation.vector - fk.translation.vector).norm();
        assert!(err < 1e-6, "tool0 from rapier vs URDF FK: {err} m");
    }
    // Stretched out at zero, the UR5's tool0 is a2 + a3 = 0.81725 m from the base axis.
    world.set_joint_positions(&[0.0; 6], None);
    let p = world.ee_pose().translation.vector;
    assert!(
        ((p.x * p.x + p.y * p.y).sqrt() - (0.425 + 0.39225 + 0.0)).abs() < 0.12,
        "{p:?}"
    );
    // Compliant and compensated, it holds still at home.
    world.set_joint_positions(&scenario.file.robot.home, None);
    world.set_compliant();
    let p0 = world.ee_pose().translation.vector;
    world.run_for(2.0)?;
    assert!((world.ee_pose().translation.vector - p0).norm() < 1e-3);
    Ok(())
}
