//! The virtual camera: the rasteriser lights the pixels K·[R|t] predicts, masks match the
//! model's silhouette, and the brass part renders as a metal.

mod common;

use nalgebra::{Point3, Vector3};
use simrig::assets::PartModel;
use simrig::camera::{GpuContext, Intrinsics, Material, RenderObject, Renderer, SceneSetup};
use simrig::dataset::geometry::{iou, look_at, near_mask, project_vertices, silhouette};

fn part() -> PartModel {
    PartModel::load(&common::root().join("sim/parts/brass_bushing/part.yaml")).expect("part")
}

/// A renderer for `k` with the brass part's mesh uploaded; returns it, the mesh index and the part.
fn brass_renderer(k: Intrinsics) -> anyhow::Result<(Renderer, usize, PartModel)> {
    let part = part();
    let mut r = Renderer::new(GpuContext::new()?, k)?;
    let mesh = r.add_mesh(&part.mesh);
    Ok((r, mesh, part))
}

#[test]
fn masks_agree_with_the_projection_of_the_model() -> anyhow::Result<()> {
    let k = Intrinsics::new(700.0, 700.0, 319.5, 239.5, 640, 480).map_err(anyhow::Error::msg)?;
    let (r, mesh, part) = brass_renderer(k)?;
    let centre = Point3::new(0.0, 0.0, 0.017);
    for (i, (az, el, dist)) in [
        (0.3f64, 0.6f64, 0.15f64),
        (2.0, 0.2, 0.2),
        (4.0, 1.2, 0.12),
        (5.5, -0.3, 0.18),
    ]
    .into_iter()
    .enumerate()
    {
        let eye = centre + Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * dist;
        let world_from_camera = look_at(&eye, &centre, &Vector3::z(), 0.2 * i as f64);
        let obj = RenderObject {
            mesh,
            pose: nalgebra::Isometry3::identity(),
            material: Material::brass(),
            id: 1,
        };
        let frame = r.render(&world_from_camera, &[obj], &SceneSetup::default())?;
        let mask: Vec<bool> = frame.ids.iter().map(|&id| id == 1).collect();
        let camera_from_part = world_from_camera.inverse();
        let proj = project_vertices(&part.mesh, &camera_from_part, &k);
        let inside = proj
            .iter()
            .flatten()
            .filter(|(u, v)| near_mask(&mask, 640, 480, *u, *v, 1.0))
            .count();
        let total = proj.iter().flatten().count();
        assert!(
            inside as f64 >= 0.99 * total as f64,
            "view {i}: {inside}/{total} vertices inside the mask"
        );
        let sil = silhouette(&part.mesh, &camera_from_part, &k);
        let score = iou(&mask, &sil);
        assert!(score >= 0.95, "view {i}: IoU {score}");
    }
    Ok(())
}

/// The reference view: the brass part from 20 cm at 35° elevation, default studio lighting.
fn reference_view() -> anyhow::Result<(image::RgbImage, String)> {
    let k = Intrinsics::new(450.0, 450.0, 159.5, 119.5, 320, 240).map_err(anyhow::Error::msg)?;
    let (r, mesh, _) = brass_renderer(k)?;
    let centre = Point3::new(0.0, 0.0, 0.017);
    let (az, el) = (0.6f64, 0.6f64);
    let eye = centre + Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * 0.2;
    let obj = RenderObject {
        mesh,
        pose: nalgebra::Isometry3::identity(),
        material: Material::brass(),
        id: 1,
    };
    let frame = r.render(
        &look_at(&eye, &centre, &Vector3::z(), 0.0),
        &[obj],
        &SceneSetup::default(),
    )?;
    let img = image::RgbImage::from_raw(frame.width, frame.height, frame.rgb)
        .ok_or_else(|| anyhow::anyhow!("frame size"))?;
    Ok((img, r.adapter_name().to_string()))
}

#[test]
fn golden_image_of_the_brass_part() -> anyhow::Result<()> {
    // Reference made on llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu), Mesa 22.3.6 (Debian 12);
    // GL / other GPUs differ by a level or two per channel, well inside the tolerance.
    let golden = common::root().join("tests/golden/brass_bushing_llvmpipe.png");
    let (img, adapter) = reference_view()?;
    if std::env::var_os("SIMRIG_BLESS").is_some() {
        img.save(&golden)?;
        std::fs::write(
            golden.with_extension("txt"),
            format!("rendered on {adapter}\n"),
        )?;
    }
    let reference = image::open(&golden)?.to_rgb8();
    assert_eq!(reference.dimensions(), img.dimensions());
    let mean_err: f64 = img
        .as_raw()
        .iter()
        .zip(reference.as_raw())
        .map(|(a, b)| (*a as f64 - *b as f64).abs())
        .sum::<f64>()
        / img.as_raw().len() as f64
        / 255.0;
    if mean_err >= 0.01 {
        let _ = img.save(std::env::temp_dir().join("brass_bushing_actual.png"));
    }
    assert!(
        mean_err < 0.01,
        "mean error {mean_err:.4} against the golden image ({adapter}); actual written to the temp folder"
    );
    Ok(())
}

#[test]
fn reading_back_a_region_gives_the_same_frame_on_a_plain_background() -> anyhow::Result<()> {
    let k = Intrinsics::new(700.0, 700.0, 319.5, 239.5, 640, 480).map_err(anyhow::Error::msg)?;
    let (r, mesh, _) = brass_renderer(k)?;
    let centre = Point3::new(0.0, 0.0, 0.017);
    let world_from_camera = look_at(
        &(centre + Vector3::new(0.12, 0.05, 0.08)),
        &centre,
        &Vector3::z(),
        0.3,
    );
    let obj = [RenderObject {
        mesh,
        pose: nalgebra::Isometry3::identity(),
        material: Material::brass(),
        id: 1,
    }];
    let full = r.render(&world_from_camera, &obj, &SceneSetup::default())?;
    let (xs, ys): (Vec<usize>, Vec<usize>) = full
        .ids
        .iter()
        .enumerate()
        .filter(|(_, id)| **id == 1)
        .map(|(i, _)| (i % 640, i / 640))
        .unzip();
    let (x0, x1) = (
        *xs.iter().min().expect("part visible") as u32,
        *xs.iter().max().expect("part visible") as u32,
    );
    let (y0, y1) = (
        *ys.iter().min().expect("part visible") as u32,
        *ys.iter().max().expect("part visible") as u32,
    );
    let pending = r.submit_region(
        &world_from_camera,
        &obj,
        &SceneSetup::default(),
        Some([x0 - 2, y0 - 2, x1 - x0 + 5, y1 - y0 + 5]),
    )?;
    let part_only = r.finish(pending)?;
    assert_eq!(full.ids, part_only.ids);
    assert_eq!(full.rgb, part_only.rgb);
    // A region outside the image is an error, not a crash.
    assert!(
        r.submit_region(
            &world_from_camera,
            &obj,
            &SceneSetup::default(),
            Some([600, 400, 100, 100])
        )
        .is_err()
    );
    Ok(())
}

#[test]
fn culling_the_back_faces_of_a_closed_part_changes_no_pixel() -> anyhow::Result<()> {
    let k = Intrinsics::new(700.0, 700.0, 319.5, 239.5, 640, 480).map_err(anyhow::Error::msg)?;
    let (mut r, closed, part) = brass_renderer(k)?;
    // The bushing is closed and faces outward, so the renderer culls its back faces...
    assert!(
        part.mesh.is_closed_outward(),
        "the reference part's mesh is closed and outward-facing"
    );
    // ...and the same mesh plus one stray triangle far behind the camera is open: drawn two-sided.
    let mut open = part.mesh.clone();
    let n = open.vertices.len() as u32;
    open.vertices.extend([
        Point3::new(5.0, 5.0, 5.0),
        Point3::new(5.1, 5.0, 5.0),
        Point3::new(5.0, 5.1, 5.0),
    ]);
    open.triangles.push([n, n + 1, n + 2]);
    assert!(!open.is_closed_outward());
    let open = r.add_mesh(&open);
    let centre = Point3::new(0.0, 0.0, 0.017);
    for (az, el) in [(0.3f64, 0.6f64), (2.5, 0.1), (4.2, 1.3), (1.0, -0.5)] {
        let eye = centre + Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * 0.15;
        let wfc = look_at(&eye, &centre, &Vector3::z(), 0.0);
        let draw = |mesh| {
            r.render(
                &wfc,
                &[RenderObject {
                    mesh,
                    pose: nalgebra::Isometry3::identity(),
                    material: Material::brass(),
                    id: 1,
                }],
                &SceneSetup::default(),
            )
        };
        let (a, b) = (draw(closed)?, draw(open)?);
        assert!(a.ids.contains(&1), "part in view");
        assert_eq!(a.ids, b.ids, "view az {az} el {el}: masks");
        let differing = a.rgb.iter().zip(&b.rgb).filter(|(x, y)| x != y).count();
        // Coincident faces (none in a clean CAD mesh) could tie in depth; allow a handful.
        assert!(
            differing <= 30,
            "view az {az} el {el}: {differing} channels differ"
        );
    }
    Ok(())
}

#[test]
fn a_red_plastic_part_renders_red_and_the_brass_part_renders_brass() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let text = std::fs::read_to_string(common::root().join("sim/parts/brass_bushing/part.yaml"))?
        .replace(
            "material: brass ",
            "material: {base_color: [0.8, 0.03, 0.03], metallic: 0.0, roughness: 0.45} ",
        );
    assert!(
        text.contains("base_color"),
        "the reference part.yaml changed"
    );
    std::fs::copy(
        common::root().join("sim/parts/brass_bushing/bushing.stl"),
        dir.path().join("bushing.stl"),
    )?;
    std::fs::write(dir.path().join("part.yaml"), text)?;
    let red = PartModel::load(&dir.path().join("part.yaml"))?;
    let brass = part();
    assert_eq!(red.material.name, "custom");
    assert_eq!(brass.material.name, "brass");
    let k = Intrinsics::new(700.0, 700.0, 319.5, 239.5, 640, 480).map_err(anyhow::Error::msg)?;
    let mut r = Renderer::new(GpuContext::new()?, k)?;
    let mesh = r.add_mesh(&brass.mesh);
    let centre = Point3::new(0.0, 0.0, 0.017);
    let eye = centre + Vector3::new(0.12, 0.05, 0.09);
    let wfc = look_at(&eye, &centre, &Vector3::z(), 0.0);
    let mean_in_mask = |p: &PartModel| -> anyhow::Result<[f64; 3]> {
        let f = r.render(
            &wfc,
            &[RenderObject {
                mesh,
                pose: nalgebra::Isometry3::identity(),
                material: p.material.render(),
                id: 1,
            }],
            &SceneSetup::default(),
        )?;
        let mut sum = [0.0; 3];
        let mut n = 0.0;
        for (i, &id) in f.ids.iter().enumerate() {
            if id == 1 {
                for c in 0..3 {
                    sum[c] += f.rgb[3 * i + c] as f64;
                }
                n += 1.0;
            }
        }
        assert!(n > 500.0, "the part is in view");
        Ok(sum.map(|s| s / n))
    };
    let [r0, g0, b0] = mean_in_mask(&red)?;
    assert!(
        r0 > 1.8 * g0 && r0 > 1.8 * b0,
        "red plastic: mean rgb {r0:.0} {g0:.0} {b0:.0}"
    );
    let [r1, g1, b1] = mean_in_mask(&brass)?;
    // Brass: yellow (red and green well above blue), and not red plastic.
    assert!(
        r1 > 1.2 * b1 && g1 > 1.1 * b1,
        "brass: mean rgb {r1:.0} {g1:.0} {b1:.0}"
    );
    assert!(g1 > 0.6 * r1, "brass is not red: {r1:.0} {g1:.0} {b1:.0}");
    Ok(())
}

#[test]
fn the_key_light_casts_the_parts_shadow_on_the_floor() -> anyhow::Result<()> {
    let k = Intrinsics::new(700.0, 700.0, 319.5, 239.5, 640, 480).map_err(anyhow::Error::msg)?;
    let (mut r, mesh, _) = brass_renderer(k)?;
    let floor = r.add_mesh(&simrig::assets::TriMeshData::cuboid([0.2, 0.2, 0.005]));
    let centre = Point3::new(0.0, 0.0, 0.017);
    let eye = centre + Vector3::new(-0.05, -0.16, 0.14);
    let wfc = look_at(&eye, &centre, &Vector3::z(), 0.0);
    // The key light 45° up from +x: the part's shadow falls towards −x.
    let light = Vector3::new(1.0, 0.0, 1.0).normalize();
    let objects = [
        RenderObject {
            mesh,
            pose: nalgebra::Isometry3::identity(),
            material: Material::brass(),
            id: 1,
        },
        RenderObject {
            mesh: floor,
            pose: nalgebra::Isometry3::translation(0.0, 0.0, -0.005),
            material: Material::plastic([0.3, 0.3, 0.3], 0.8),
            id: 2,
        },
    ];
    // A cell lit mostly by one lamp (the environment at a third of the default).
    let render = |shadow: bool| -> anyhow::Result<simrig::camera::Frame> {
        let mut setup = SceneSetup::default();
        setup.lights[0].direction = light;
        setup.environment = 0.3;
        if shadow {
            setup.shadow = Some(simrig::camera::ShadowFocus {
                centre,
                radius: 0.12,
                softness: simrig::camera::SHADOW_SOFTNESS,
            });
            setup.occluder = Some(simrig::camera::Occluder {
                centre,
                radius: 0.02,
                id: 1,
            });
        }
        Ok(r.render(&wfc, &objects, &setup)?)
    };
    // The floor's mean brightness over 5×5 px at (x, y) on it.
    let floor_at = |f: &simrig::camera::Frame, x: f64, y: f64| {
        let (u, v) = k
            .project(&(wfc.inverse() * Point3::new(x, y, 0.0)))
            .expect("in front");
        let (mut sum, mut n) = (0.0, 0.0);
        for dv in -2..=2 {
            for du in -2..=2 {
                let i = (v.round() as i64 + dv) as usize * 640 + (u.round() as i64 + du) as usize;
                assert_eq!(f.ids[i], 2, "the floor at ({x}, {y})");
                sum += f.rgb[3 * i..3 * i + 3]
                    .iter()
                    .map(|&c| c as f64)
                    .sum::<f64>()
                    / 3.0;
                n += 1.0;
            }
        }
        sum / n
    };
    let (with, without) = (render(true)?, render(false)?);
    // The key light's shadow: 2 cm from the axis, away from the light against towards it.
    let (shade, lit) = (floor_at(&with, -0.02, 0.0), floor_at(&with, 0.02, 0.0));
    assert!(
        shade < 0.8 * lit,
        "with the shadow: {shade:.0} beside the part against {lit:.0} on the lit side"
    );
    let (a, b) = (
        floor_at(&without, -0.02, 0.0),
        floor_at(&without, 0.02, 0.0),
    );
    assert!(
        (a - b).abs() < 0.1 * b,
        "without it the two sides match: {a:.0}, {b:.0}"
    );
    // The contact shadow: the floor just beside the part (across the light, out of its shadow)
    // darker than 6 cm away; without the occluder, the same.
    let (near, far) = (floor_at(&with, 0.0, -0.014), floor_at(&with, 0.0, 0.06));
    assert!(
        near < 0.95 * far,
        "contact shadow: {near:.0} beside the part against {far:.0} away"
    );
    let (near, far) = (
        floor_at(&without, 0.0, -0.014),
        floor_at(&without, 0.0, 0.06),
    );
    assert!(
        (near - far).abs() < 0.05 * far,
        "without: {near:.0} and {far:.0}"
    );
    Ok(())
}
