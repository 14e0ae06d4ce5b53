//! A tool description (a gripper from its own package) mounted on an arm description, as a
//! robot integrator bolts a Robotiq hand onto a UR flange: both URDFs stay as shipped and are
//! composed into one robot tree at load time, with a fixed joint from the arm's link to the
//! tool's root link.

use super::robot::UrdfError;
use rapier3d_urdf::urdf_rs;
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// Where and how a tool's URDF is mounted on the arm's.
#[derive(Debug, Clone, PartialEq)]
pub struct ToolMount {
    /// The tool's URDF file (already resolved).
    pub urdf: PathBuf,
    /// The arm link the tool is bolted to (e.g. `tool0` or `flange`).
    pub parent_link: String,
    /// The tool root's position (m) in `parent_link`'s frame.
    pub xyz: [f64; 3],
    /// The tool root's roll, pitch, yaw (rad) in `parent_link`'s frame (URDF convention).
    pub rpy: [f64; 3],
    /// Prepended to every link, joint and `<mimic>` name of the tool (e.g. `robotiq_`), so
    /// that names the two descriptions share (`base_link`) stay apart.
    pub prefix: String,
}

impl ToolMount {
    /// The name of the fixed joint that carries the tool.
    pub fn joint_name(&self) -> String {
        format!("{}mount", self.prefix)
    }
}

/// Appends the tool's links and joints (renamed with the prefix) to the arm's and joins the
/// tool's root link to `parent_link`. Err names the scenario's fix for a clash or a missing link.
pub(super) fn mount_tool(
    arm_path: &Path,
    arm: &mut urdf_rs::Robot,
    mut tool: urdf_rs::Robot,
    tool_root: &str,
    mount: &ToolMount,
) -> Result<(), UrdfError> {
    let invalid = |element: String, message: String| UrdfError::Invalid {
        path: mount.urdf.clone(),
        element,
        message,
    };
    if !arm.links.iter().any(|l| l.name == mount.parent_link) {
        let links: Vec<&str> = arm.links.iter().map(|l| l.name.as_str()).collect();
        return Err(UrdfError::Invalid {
            path: arm_path.to_path_buf(),
            element: format!("link {:?}", mount.parent_link),
            message: format!(
                "robot.tool.parent_link names no link of the arm: expected one of {links:?}"
            ),
        });
    }
    prefix_names(&mut tool, &mount.prefix);
    let p = &mount.prefix;
    let arm_links: HashSet<&str> = arm.links.iter().map(|l| l.name.as_str()).collect();
    let arm_joints: HashSet<&str> = arm.joints.iter().map(|j| j.name.as_str()).collect();
    let clash = |kind: &str, name: &str| {
        invalid(
            format!("{kind} {name:?}"),
            format!(
                "the arm ({}) has a {kind} of this name too: set robot.tool.prefix (e.g. \
                 `prefix: tool_`) to keep the tool's names apart",
                arm_path.display()
            ),
        )
    };
    if let Some(l) = tool
        .links
        .iter()
        .find(|l| arm_links.contains(l.name.as_str()))
    {
        return Err(clash("link", &l.name));
    }
    let mount_joint = mount.joint_name();
    if let Some(j) = tool
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .chain(std::iter::once(mount_joint.as_str()))
        .find(|j| arm_joints.contains(j))
    {
        return Err(clash("joint", j));
    }
    arm.joints.push(urdf_rs::Joint {
        name: mount_joint,
        joint_type: urdf_rs::JointType::Fixed,
        origin: urdf_rs::Pose {
            xyz: urdf_rs::Vec3(mount.xyz),
            rpy: urdf_rs::Vec3(mount.rpy),
        },
        parent: urdf_rs::LinkName {
            link: mount.parent_link.clone(),
        },
        child: urdf_rs::LinkName {
            link: format!("{p}{tool_root}"),
        },
        axis: Default::default(),
        limit: Default::default(),
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    });
    arm.links.append(&mut tool.links);
    arm.joints.append(&mut tool.joints);
    arm.materials.append(&mut tool.materials);
    Ok(())
}

/// Prepends `p` to every link, joint and mimic name of `tool` (and the links its joints join).
fn prefix_names(tool: &mut urdf_rs::Robot, p: &str) {
    for l in &mut tool.links {
        l.name = format!("{p}{}", l.name);
    }
    for j in &mut tool.joints {
        j.name = format!("{p}{}", j.name);
        j.parent.link = format!("{p}{}", j.parent.link);
        j.child.link = format!("{p}{}", j.child.link);
        if let Some(m) = &mut j.mimic {
            m.joint = format!("{p}{}", m.joint);
        }
    }
}
