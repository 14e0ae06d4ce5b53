//! The robot in a rerun recording as its URDF tree: `world/robot/<root>` carries the root's
//! world pose, each joint is an entity under its parent link (`.../<parent>/<joint>`) carrying
//! `parent_from_child`, and the child link sits under its joint, with its visuals
//! (`.../<link>/visual_<k>`: their URDF origin, meshes with vertex normals in the URDF's
//! colour, or a palette colour per link when the URDF gives none).

use super::{RecordError, RrdRecorder};
use crate::assets::{RobotModel, load_mesh};
use crate::math::rot_from_rpy;
use nalgebra::{Isometry3, Point3};
use rapier3d_urdf::urdf_rs;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Colours for links whose URDF gives none (a muted palette, cycled in link order).
const PALETTE: [[f32; 4]; 6] = [
    [0.78, 0.78, 0.80, 1.0],
    [0.96, 0.55, 0.15, 1.0],
    [0.35, 0.55, 0.85, 1.0],
    [0.55, 0.75, 0.40, 1.0],
    [0.85, 0.40, 0.45, 1.0],
    [0.60, 0.50, 0.80, 1.0],
];

/// The robot's links and joints as entity paths.
#[derive(Debug, Default)]
pub(super) struct RobotTree {
    /// Link → its entity path.
    link_path: BTreeMap<String, String>,
    /// Child link → (parent link, the joint's entity path, the joint's origin).
    parent: BTreeMap<String, (String, String, Isometry3<f64>)>,
    /// Links whose poses are not streamed (massless links): their joint's origin is logged
    /// static once, at the first streamed frame.
    statics_done: std::sync::OnceLock<()>,
}

fn origin(o: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::from(nalgebra::Vector3::from(o.xyz.0)),
        rot_from_rpy(o.rpy.0),
    )
}

impl RobotTree {
    fn of(model: &RobotModel) -> Self {
        let urdf = &model.urdf;
        let mut tree = RobotTree::default();
        let children: BTreeSet<&str> = urdf.joints.iter().map(|j| j.child.link.as_str()).collect();
        let mut pending: Vec<String> = urdf
            .links
            .iter()
            .map(|l| l.name.clone())
            .filter(|l| !children.contains(l.as_str()))
            .collect();
        for root in &pending {
            tree.link_path
                .insert(root.clone(), format!("world/robot/{root}"));
        }
        // Breadth first from the roots; a URDF is a tree, so every link is reached once.
        while let Some(link) = pending.pop() {
            let base = tree.link_path[&link].clone();
            for j in urdf.joints.iter().filter(|j| j.parent.link == link) {
                let joint_path = format!("{base}/{}", j.name);
                tree.link_path.insert(
                    j.child.link.clone(),
                    format!("{joint_path}/{}", j.child.link),
                );
                tree.parent.insert(
                    j.child.link.clone(),
                    (link.clone(), joint_path, origin(&j.origin)),
                );
                pending.push(j.child.link.clone());
            }
        }
        tree
    }

    /// `world_from_link`: streamed, or its parent's with the joint's origin.
    fn world_from(&self, link: &str, poses: &BTreeMap<&str, &Isometry3<f64>>) -> Isometry3<f64> {
        if let Some(p) = poses.get(link) {
            return **p;
        }
        match self.parent.get(link) {
            Some((parent, _, o)) => self.world_from(parent, poses) * o,
            None => Isometry3::identity(),
        }
    }
}

/// Vertex normals: each vertex the normalised sum of its triangles' area-weighted normals.
fn vertex_normals(pos: &[[f32; 3]], tri: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let p = |i: u32| Point3::from(pos.get(i as usize).copied().unwrap_or_default());
    let mut n = vec![nalgebra::Vector3::<f32>::zeros(); pos.len()];
    for t in tri {
        let face = (p(t[1]) - p(t[0])).cross(&(p(t[2]) - p(t[0])));
        for &i in t {
            if let Some(v) = n.get_mut(i as usize) {
                *v += face;
            }
        }
    }
    n.iter()
        .map(|v| {
            let u = v.try_normalize(1e-20).unwrap_or_else(nalgebra::Vector3::z);
            [u.x, u.y, u.z]
        })
        .collect()
}

impl RrdRecorder {
    /// Logs the robot's tree and its visuals once; animate it with
    /// [`RrdRecorder::log_link_poses`].
    pub fn log_robot_visuals(&self, model: &RobotModel) -> Result<(), RecordError> {
        let tree = self.robot.get_or_init(|| RobotTree::of(model));
        for (n, link) in model.urdf.links.iter().enumerate() {
            let Some(base) = tree.link_path.get(&link.name) else {
                continue;
            };
            for (k, vis) in link.visual.iter().enumerate() {
                let entity = format!("{base}/visual_{k}");
                let colour = vis
                    .material
                    .as_ref()
                    .and_then(|m| m.color.as_ref())
                    .map(|c| c.rgba.0.map(|x| x as f32))
                    .unwrap_or(PALETTE[n % PALETTE.len()]);
                self.rec()
                    .log_static(
                        entity.as_str(),
                        &super::rerun_transform(&origin(&vis.origin)),
                    )
                    .map_err(|e| self.err(e))?;
                self.log_geometry(&entity, &vis.geometry, colour)?;
            }
        }
        Ok(())
    }

    fn log_geometry(
        &self,
        entity: &str,
        geometry: &urdf_rs::Geometry,
        colour: [f32; 4],
    ) -> Result<(), RecordError> {
        let [r, g, b, a] = colour.map(|c| (c.clamp(0.0, 1.0) * 255.0) as u8);
        let rgba = rerun::Rgba32::from_unmultiplied_rgba(r, g, b, a);
        match geometry {
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let m = load_mesh(Path::new(filename)).map_err(|e| self.err(e))?;
                let s = scale.map(|s| s.0).unwrap_or([1.0; 3]);
                let pos: Vec<[f32; 3]> = m
                    .vertices
                    .iter()
                    .map(|p| {
                        [
                            (p.x * s[0]) as f32,
                            (p.y * s[1]) as f32,
                            (p.z * s[2]) as f32,
                        ]
                    })
                    .collect();
                let normals = vertex_normals(&pos, &m.triangles);
                let mesh = rerun::Mesh3D::new(pos)
                    .with_triangle_indices(m.triangles.clone())
                    .with_vertex_normals(normals)
                    .with_albedo_factor(rgba);
                self.rec().log_static(entity, &mesh)
            }
            urdf_rs::Geometry::Box { size } => {
                let half = size.0.map(|x| (x / 2.0) as f32);
                let b = rerun::Boxes3D::from_half_sizes([half])
                    .with_colors([rgba])
                    .with_fill_mode(rerun::FillMode::Solid);
                self.rec().log_static(entity, &b)
            }
            _ => return Ok(()),
        }
        .map_err(|e| self.err(e))
    }

    /// Logs the robot's pose at the current time from `world_from_link` of its links: the
    /// root's world pose, and each joint's `parent_from_child`.
    pub fn log_link_poses(&self, poses: &[(String, Isometry3<f64>)]) -> Result<(), RecordError> {
        let Some(tree) = self.robot.get() else {
            return Ok(());
        };
        let by_name: BTreeMap<&str, &Isometry3<f64>> =
            poses.iter().map(|(n, p)| (n.as_str(), p)).collect();
        if tree.statics_done.set(()).is_ok() {
            for (child, (_, joint, o)) in &tree.parent {
                if !by_name.contains_key(child.as_str()) {
                    self.rec()
                        .log_static(joint.as_str(), &super::rerun_transform(o))
                        .map_err(|e| self.err(e))?;
                }
            }
        }
        for (name, pose) in poses {
            let (entity, relative) = match tree.parent.get(name) {
                Some((parent, joint, _)) => {
                    let world_from_parent = tree.world_from(parent, &by_name);
                    (joint.as_str(), world_from_parent.inverse() * pose)
                }
                None => match tree.link_path.get(name) {
                    Some(path) => (path.as_str(), *pose),
                    None => continue,
                },
            };
            self.rec()
                .log(entity, &super::rerun_transform(&relative))
                .map_err(|e| self.err(e))?;
        }
        Ok(())
    }
}
