//! Building the robot in rapier: the roles of its joints (arm, fingers, end effector),
//! the multibody from the URDF, and where each controlled DoF lives in it.

use super::*;

pub(super) fn cfg_err(key: &str, message: String) -> WorldError {
    WorldError::Config {
        key: key.into(),
        message,
    }
}

/// The end-effector link and the names of the arm and finger joints, checked against the
/// URDF (the arm defaults to the movable joints from the root to the end effector).
pub(super) fn joint_roles(
    model: &RobotModel,
    ee_link: &str,
    arm_joints: Option<&[String]>,
    gripper_cfg: Option<&GripperConfig>,
) -> Result<(usize, Vec<String>, Vec<String>), WorldError> {
    let ee = model.link_index(ee_link).ok_or_else(|| {
        cfg_err(
            "robot.ee_link",
            format!("{ee_link:?} is not a link of {}", model.path.display()),
        )
    })?;
    let gripper_names: Vec<String> = gripper_cfg.map(|g| g.joints.clone()).unwrap_or_default();
    // Kinds, limits and mimics are checked by `gripper::finger_axes`.
    if let Some(g) = gripper_names
        .iter()
        .find(|g| model.joint_index(g).is_none())
    {
        return Err(cfg_err(
            "robot.gripper.joints",
            format!("{g:?} is not a joint of the URDF"),
        ));
    }
    let arm_names: Vec<String> = match arm_joints {
        Some(names) => names.to_vec(),
        None => model
            .chain_to(ee)
            .into_iter()
            .filter(|&j| {
                model.joints[j].kind.is_movable() && !gripper_names.contains(&model.joints[j].name)
            })
            .map(|j| model.joints[j].name.clone())
            .collect(),
    };
    if arm_names.is_empty() {
        return Err(cfg_err(
            "robot.arm_joints",
            format!("no movable joint between the root and {ee_link:?}"),
        ));
    }
    Ok((ee, arm_names, gripper_names))
}

/// Where each movable URDF joint lives in rapier: the child body, its multibody link and the
/// multibody.
pub(super) type JointDofs = Vec<Option<(RigidBodyHandle, usize, MultibodyIndex)>>;

/// Builds the robot as one multibody (rapier3d-urdf): the body of every URDF link rapier kept
/// and the multibody place of every movable joint.
pub(super) fn build_multibody(
    model: &RobotModel,
    world_from_base: Isometry3<f64>,
    collision_meshes: CollisionMeshes,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    multibodies: &mut MultibodyJointSet,
) -> (Vec<Option<RigidBodyHandle>>, JointDofs) {
    let (loader_urdf, loader_shift) = reroot_empty_root(model, world_from_base);
    let options = UrdfLoaderOptions {
        create_colliders_from_collision_shapes: true,
        create_colliders_from_visual_shapes: false,
        make_roots_fixed: true,
        shift: crate::math::pose_from_iso(&loader_shift),
        collider_blueprint: ColliderBuilder::default().density(0.0).friction(0.6),
        ..Default::default()
    };
    let dir = model.path.parent().unwrap_or(std::path::Path::new("."));
    let mut urdf_robot = UrdfRobot::from_robot(&loader_urdf, options, dir);
    if collision_meshes == CollisionMeshes::ConvexParts {
        for c in urdf_robot
            .links
            .iter_mut()
            .flat_map(|l| l.colliders.iter_mut())
        {
            if let Some(mesh) = c.collider.shape().as_trimesh() {
                let parts = convex_parts(mesh);
                c.collider.set_shape(parts);
            }
        }
    }
    // The loader's indices refer to `loader_urdf`; map them to the model by name.
    let link_index: Vec<Option<usize>> = urdf_robot
        .links
        .iter()
        .map(|l| model.link_index(&loader_urdf.links[l.urdf_link_index].name))
        .collect();
    let joint_source: Vec<Option<usize>> = urdf_robot
        .joints
        .iter()
        .map(|j| model.joint_index(&loader_urdf.joints[j.source_urdf_joint_index()].name))
        .collect();
    let mut handles = urdf_robot.insert_using_multibody_joints(
        bodies,
        colliders,
        multibodies,
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );
    let mut link_bodies = vec![None; model.links.len()];
    for (h, li) in handles.links.iter().zip(&link_index) {
        if let Some(li) = *li {
            link_bodies[li] = Some(h.body);
        }
    }
    let mut dof_of_joint: JointDofs = vec![None; model.joints.len()];
    for (jh, src) in handles.joints.iter_mut().zip(&joint_source) {
        if let (Some(_), Some(src)) = (jh.joint, *src)
            && model.joints[src].kind.is_movable()
            && let Some(link) = multibodies.rigid_body_link(jh.link2)
        {
            dof_of_joint[src] = Some((jh.link2, link.id, link.multibody));
        }
    }
    (link_bodies, dof_of_joint)
}

/// The controlled DoF of joint `name` (its generalised-coordinate offset is filled in later);
/// every DoF must be in the same multibody.
pub(super) fn make_dof(
    model: &RobotModel,
    dof_of_joint: &JointDofs,
    name: &str,
    key: &str,
    multibody: &mut Option<MultibodyIndex>,
) -> Result<Dof, WorldError> {
    let j = model
        .joint_index(name)
        .ok_or_else(|| cfg_err(key, format!("{name:?} is not a joint of the URDF")))?;
    if !model.joints[j].kind.is_movable() {
        return Err(cfg_err(
            key,
            format!("{name:?} is a fixed joint: expected a movable one"),
        ));
    }
    let (body, link, mb) = dof_of_joint[j].ok_or_else(|| {
        cfg_err(
            key,
            format!("joint {name:?} was not built as a multibody joint"),
        )
    })?;
    if *multibody.get_or_insert(mb) != mb {
        return Err(cfg_err(
            key,
            format!("joint {name:?} is not in the same kinematic tree as the others"),
        ));
    }
    let axis = if model.joints[j].kind == JointKind::Prismatic {
        JointAxis::LinX
    } else {
        JointAxis::AngX
    };
    Ok(Dof {
        model_joint: j,
        body,
        link,
        dof: 0,
        axis,
    })
}

/// The generalised-coordinate offset of every multibody link (links are stored parent-first),
/// after settling the root type (fixed) so that the DoF count is final.
pub(super) fn dof_offsets(
    multibodies: &mut MultibodyJointSet,
    multibody: MultibodyIndex,
    bodies: &mut RigidBodySet,
) -> Result<Vec<usize>, WorldError> {
    let mb = multibodies
        .get_multibody_mut(multibody)
        .ok_or_else(|| cfg_err("robot.urdf", "the multibody was not created".into()))?;
    mb.forward_kinematics(bodies, true);
    mb.update_rigid_bodies(bodies, true);
    let mut offsets = Vec::with_capacity(mb.num_links());
    let mut acc = 0;
    for l in mb.links() {
        offsets.push(acc);
        acc += l.joint.ndofs();
    }
    Ok(offsets)
}

/// The body that carries the end effector (it may be a frame rapier merged into an ancestor
/// body) and `body_from_ee`.
pub(super) fn ee_carrier(
    model: &RobotModel,
    link_bodies: &[Option<RigidBodyHandle>],
    ee: usize,
) -> Result<(RigidBodyHandle, Isometry3<f64>), WorldError> {
    let mut carrier = ee;
    while link_bodies[carrier].is_none() {
        let Some(j) = model.parent_joint[carrier] else {
            break;
        };
        carrier = model.joints[j].parent;
    }
    let ee_body = link_bodies[carrier].ok_or_else(|| {
        cfg_err(
            "robot.ee_link",
            "no body carries the end-effector link".into(),
        )
    })?;
    let fk = model.forward_kinematics(&vec![0.0; model.joints.len()]);
    Ok((ee_body, fk[carrier].inverse() * fk[ee]))
}

/// The convex decomposition of a link's collision mesh, computed once per mesh in a process
/// (every trial builds a new world with the same robot).
fn convex_parts(mesh: &rapier3d::parry::shape::TriMesh) -> SharedShape {
    let data = crate::assets::TriMeshData {
        vertices: mesh
            .vertices()
            .iter()
            .map(|v| nalgebra::Point3::from(crate::math::v64(*v)))
            .collect(),
        triangles: mesh.indices().to_vec(),
    };
    crate::world::convex_decomposition(&data)
}
