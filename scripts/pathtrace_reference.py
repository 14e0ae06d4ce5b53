"""A path-traced reference dataset of a part, rendered by Blender Cycles (the PyPI `bpy` wheel),
in the clean-pvnet layout simrig reads (`simrig gap`, `simrig eval --dataset DIR --all-images`):
rgb/{i}.jpg, mask/{i}.png, pose/pose{i}.npy (3x4 float64 camera_from_part, OpenCV camera frame),
camera.txt, model.ply, diameter.txt; and scene/{i}.json, what the frame shows (the lights, the
world, the floor, the boxes, the part's roughness, the view transform), from which simrig draws
the same scene with its own renderer (`simrig gap`'s side-by-side images, tests/calibration.rs).

The part stands upright on a floor at the world origin, brass as a Principled BSDF (metallic 1,
roughness 0.15-0.35, base colour the linear F0 of brass), lit by a uniform environment and two
area lights; `white`: a white floor; `table`: a wood-grain floor with three coloured boxes beside
the part. Cameras are drawn as simrig's dataset draws them (distance, elevation, azimuth, roll
about the view axis, looking at the part's middle). The mask is a second, one-sample render with
the part white and everything else held out, so what occludes the part is cut from its mask.

usage: python pathtrace_reference.py MESH.stl OUT_DIR {white|table} IMAGES SEED
           [--fx 900 --fy 900 --cx 319.5 --cy 239.5 --width 640 --height 480 --samples 32]
           [--view AgX|Standard]
Run it with scripts/pathtrace-reference.sh, which makes the venv with the pinned bpy.
"""
import argparse
import json
import math
import shutil
import struct
import time
from pathlib import Path

import bpy
import numpy as np

BRASS = (0.91, 0.78, 0.42)


def parse():
    p = argparse.ArgumentParser()
    p.add_argument("mesh", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("scene", choices=["white", "table"])
    p.add_argument("images", type=int)
    p.add_argument("seed", type=int)
    for name, default in [("fx", 900.0), ("fy", 900.0), ("cx", 319.5), ("cy", 239.5)]:
        p.add_argument(f"--{name}", type=float, default=default)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--samples", type=int, default=32)
    p.add_argument("--view", choices=["AgX", "Standard"], default="AgX",
                   help="Blender's view transform: AgX (a film-like curve, pale highlights) or Standard (plain sRGB)")
    return p.parse_args()


def read_stl(path):
    """Triangles (n, 3, 3) of a binary or ASCII STL."""
    data = path.read_bytes()
    n = struct.unpack_from("<I", data, 80)[0] if len(data) >= 84 else 0
    if len(data) == 84 + 50 * n:
        rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=n, offset=84)
        return rec["v"].astype(np.float64)
    verts = [list(map(float, l.split()[1:4])) for l in data.decode().splitlines() if l.strip().startswith("vertex")]
    return np.array(verts, dtype=np.float64).reshape(-1, 3, 3)


def material(name, color, metallic, roughness):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    b = m.node_tree.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (*color, 1.0)
    b.inputs["Metallic"].default_value = metallic
    b.inputs["Roughness"].default_value = roughness
    return m


def wood(rng):
    """A wood-grain floor material and what describes it (its two colours, linear)."""
    m = material("wood", (0.35, 0.2, 0.1), 0.0, 0.55)
    nodes, links = m.node_tree.nodes, m.node_tree.links
    wave = nodes.new("ShaderNodeTexWave")
    scale, distortion = float(rng.uniform(8, 20)), float(rng.uniform(3, 8))
    wave.inputs["Scale"].default_value = scale
    wave.inputs["Distortion"].default_value = distortion
    ramp = nodes.new("ShaderNodeValToRGB")
    dark, light = rng.uniform(0.08, 0.2), rng.uniform(0.3, 0.55)
    dark_c, light_c = (dark * 1.6, dark, dark * 0.5), (light * 1.4, light, light * 0.55)
    ramp.color_ramp.elements[0].color = (*dark_c, 1.0)
    ramp.color_ramp.elements[1].color = (*light_c, 1.0)
    links.new(wave.outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    desc = {"kind": "wood", "dark": [float(c) for c in dark_c], "light": [float(c) for c in light_c],
            "roughness": 0.55, "scale": scale, "distortion": distortion}
    return m, desc


def box(name, size, at, mat):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=at)
    o = bpy.context.active_object
    o.name = name
    o.scale = size
    o.data.materials.append(mat)
    return o


def build_scene(args, rng, tris):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = args.samples
    sc.render.resolution_x, sc.render.resolution_y = args.width, args.height
    sc.render.resolution_percentage = 100
    sc.render.threads_mode = "AUTO"
    sc.view_settings.view_transform = args.view
    mesh = bpy.data.meshes.new("part")
    verts = tris.reshape(-1, 3)
    mesh.from_pydata(verts.tolist(), [], [(3 * i, 3 * i + 1, 3 * i + 2) for i in range(len(tris))])
    mesh.validate()
    part = bpy.data.objects.new("part", mesh)
    sc.collection.objects.link(part)
    bpy.ops.object.select_all(action="DESELECT")
    part.select_set(True)
    bpy.context.view_layer.objects.active = part
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.remove_doubles(threshold=1e-7)
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.object.shade_auto_smooth(angle=math.radians(35))
    part.data.materials.append(material("brass", BRASS, 1.0, 0.25))
    world = bpy.data.worlds.new("world")
    sc.world = world
    world.use_nodes = True
    if args.scene == "white":
        floor_mat = material("floor", (0.8, 0.8, 0.8), 0.0, 0.6)
        floor = {"kind": "plain", "color": [0.8, 0.8, 0.8], "roughness": 0.6}
    else:
        floor_mat, floor = wood(rng)
    others = [box("floor", (2.0, 2.0, 0.01), (0.0, 0.0, -0.005), floor_mat)]
    boxes = []
    if args.scene == "table":
        for k in range(3):
            r, a = rng.uniform(0.07, 0.15), rng.uniform(0, 2 * math.pi)
            s = rng.uniform(0.03, 0.06, 3)
            col = tuple(float(c) for c in rng.uniform(0.05, 0.8, 3))
            rough = float(rng.uniform(0.3, 0.8))
            m = material(f"box{k}", col, 0.0, rough)
            at = (r * math.cos(a), r * math.sin(a), s[2] / 2)
            others.append(box(f"box{k}", tuple(s), at, m))
            boxes.append({"size": [float(v) for v in s], "centre": [float(v) for v in at],
                          "color": list(col), "roughness": rough})
    lights = []
    for k in range(2):
        data = bpy.data.lights.new(f"area{k}", "AREA")
        data.size = 0.3
        light = bpy.data.objects.new(f"area{k}", data)
        sc.collection.objects.link(light)
        lights.append(light)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    c = cam.data
    c.sensor_fit = "HORIZONTAL"
    c.sensor_width = 36.0
    c.lens = args.fx / args.width * 36.0
    sc.render.pixel_aspect_x, sc.render.pixel_aspect_y = 1.0, args.fx / args.fy
    big = max(args.width, args.height)
    c.shift_x = ((args.width - 1) / 2 - args.cx) / big
    c.shift_y = (args.cy - (args.height - 1) / 2) / big
    c.clip_start, c.clip_end = 0.005, 10.0
    return sc, part, others, lights, cam, {"floor": floor, "boxes": boxes}


def randomise(args, rng, sc, part, lights):
    """Draws the frame's roughness, world and lights; returns what it drew."""
    rough = float(rng.uniform(0.15, 0.35))
    part.active_material.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = rough
    bg = sc.world.node_tree.nodes["Background"]
    tint = (1.0, 1.0, 1.0) if args.scene == "white" else (1.0, 0.93, 0.82)
    bg.inputs["Color"].default_value = (*tint, 1.0)
    strength = float(rng.uniform(0.15, 0.45))
    bg.inputs["Strength"].default_value = strength
    drawn = []
    for light in lights:
        az, el, d = rng.uniform(0, 2 * math.pi), rng.uniform(0.6, 1.4), rng.uniform(0.5, 1.0)
        light.location = (d * math.cos(el) * math.cos(az), d * math.cos(el) * math.sin(az), d * math.sin(el))
        direction = -np.array(light.location)
        light.rotation_euler = look_rotation(direction / np.linalg.norm(direction), 0.0)
        light.data.energy = float(rng.uniform(4, 16))
        drawn.append({"kind": "area", "location": [float(v) for v in light.location],
                      "energy": light.data.energy, "size": light.data.size})
    return {"part": {"base_color": list(BRASS), "metallic": 1.0, "roughness": rough},
            "world": {"color": list(tint), "strength": strength}, "lights": drawn}


def look_rotation(forward, roll):
    """Blender Euler rotation whose -Z looks along `forward` (world up +Z), rolled about it."""
    import mathutils

    f = mathutils.Vector(forward)
    q = f.to_track_quat("-Z", "Y")
    return (q @ mathutils.Quaternion((0.0, 0.0, 1.0), roll)).to_euler()


def camera_pose(rng, centre):
    """world_from_camera of an OpenCV camera (x right, y down, z forward) and its eye."""
    d, el, az, roll = rng.uniform(0.12, 0.30), rng.uniform(0.2, 1.4), rng.uniform(0, 2 * math.pi), rng.uniform(-0.5, 0.5)
    target = centre + rng.normal(0.0, 0.004, 3)
    eye = target + d * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    r, u = math.cos(roll) * r + math.sin(roll) * u, -math.sin(roll) * r + math.cos(roll) * u
    return np.column_stack([r, -u, f]), eye, f, roll


def main():
    args = parse()
    rng = np.random.default_rng(args.seed)
    tris = read_stl(args.mesh)
    out = args.out
    if out.exists():
        shutil.rmtree(out)
    for sub in ["rgb", "mask", "pose", "scene"]:
        (out / sub).mkdir(parents=True)
    sc, part, others, lights, cam, fixed = build_scene(args, rng, tris)
    verts = np.unique(tris.reshape(-1, 3), axis=0)
    centre = np.array([0.0, 0.0, (verts[:, 2].min() + verts[:, 2].max()) / 2])
    K = np.array([[args.fx, 0, args.cx], [0, args.fy, args.cy], [0, 0, 1.0]])
    start = time.time()
    for i in range(args.images):
        drawn = randomise(args, rng, sc, part, lights)
        R, eye, f, roll = camera_pose(rng, centre)
        cam.location = tuple(eye)
        cam.rotation_euler = look_rotation(f, roll)
        bpy.context.view_layer.update()
        render(sc, out / "rgb" / f"{i}.jpg", part, others, args, mask=False)
        render(sc, out / "mask" / f"{i}.png", part, others, args, mask=True)
        pose = np.hstack([R.T, (-R.T @ eye).reshape(3, 1)])
        np.save(out / "pose" / f"pose{i}.npy", np.ascontiguousarray(pose))  # C order, as clean-pvnet writes
        check_label(out / "mask" / f"{i}.png", pose, K, verts, i)
        scene = {"renderer": f"Blender Cycles {bpy.app.version_string}", "samples": args.samples,
                 "view": args.view, "exposure": 0.0, **drawn, **fixed}
        (out / "scene" / f"{i}.json").write_text(json.dumps(scene, indent=1) + "\n")
        print(f"{i + 1}/{args.images} {time.time() - start:.1f} s", flush=True)
    np.savetxt(out / "camera.txt", K)
    d = max(np.linalg.norm(a - b) for a in verts[:: max(1, len(verts) // 400)] for b in verts)
    (out / "diameter.txt").write_text(f"{d:.9f}\n")
    write_ply(out / "model.ply", tris)
    print(f"{args.images} images in {time.time() - start:.1f} s ({args.samples} samples)")


def render(sc, path, part, others, args, mask):
    """The image, or the part's mask: white where it is seen, everything else held out."""
    if mask:
        white = bpy.data.materials.get("mask_white") or emission_white()
        part.data.materials[0] = white
        for o in others:
            o.is_holdout = True
        sc.cycles.samples, sc.cycles.filter_width, sc.cycles.use_denoising = 1, 0.01, False
        sc.render.film_transparent = True
        sc.view_settings.view_transform = "Standard"
        sc.render.image_settings.file_format = "PNG"
        sc.render.image_settings.color_mode = "BW"
        # Undithered and fully compressed: a two-level mask of about 1 kB, not 50 kB of noise.
        sc.render.image_settings.compression = 100
        sc.render.dither_intensity = 0.0
        saved = sc.world.node_tree.nodes["Background"].inputs["Strength"].default_value
        sc.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    else:
        sc.render.image_settings.file_format = "JPEG"
        sc.render.image_settings.color_mode = "RGB"
        sc.render.image_settings.quality = 95
    sc.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    if mask:
        part.data.materials[0] = bpy.data.materials["brass"]
        for o in others:
            o.is_holdout = False
        sc.cycles.samples, sc.cycles.filter_width, sc.cycles.use_denoising = args.samples, 1.5, True
        sc.render.film_transparent = False
        sc.render.dither_intensity = 1.0
        sc.view_settings.view_transform = args.view
        sc.world.node_tree.nodes["Background"].inputs["Strength"].default_value = saved


def emission_white():
    m = bpy.data.materials.new("mask_white")
    m.use_nodes = True
    nodes, links = m.node_tree.nodes, m.node_tree.links
    nodes.clear()
    e = nodes.new("ShaderNodeEmission")
    e.inputs["Strength"].default_value = 1.0
    o = nodes.new("ShaderNodeOutputMaterial")
    links.new(e.outputs["Emission"], o.inputs["Surface"])
    return m


def check_label(mask_path, pose, K, verts, i):
    """The label's projection of the part's vertices lies in the rendered mask (unoccluded ones)."""
    img = bpy.data.images.load(str(mask_path))
    w, h = img.size
    px = np.array(img.pixels[:]).reshape(h, w, -1)[::-1, :, 0]
    bpy.data.images.remove(img)
    p = (pose[:, :3] @ verts.T).T + pose[:, 3]
    uv = (K @ (p / p[:, 2:3]).T).T[:, :2]
    inside = [(0 <= u < w and 0 <= v < h) for u, v in uv]
    near = lambda u, v: px[max(v - 1, 0):v + 2, max(u - 1, 0):u + 2].max() > 0.5  # within a pixel
    hit = [near(int(round(u)), int(round(v))) for (u, v), ok in zip(uv, inside) if ok]
    share = sum(hit) / max(len(hit), 1)
    if share < 0.9:
        print(f"image {i}: only {share:.0%} of the part's vertices project into its mask (occluded?)")


def write_ply(path, tris):
    verts, faces = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
    faces = faces.reshape(-1, 3)
    lines = ["ply", "format ascii 1.0", "comment path-traced reference, metres", f"element vertex {len(verts)}",
             "property float x", "property float y", "property float z", f"element face {len(faces)}",
             "property list uchar int vertex_indices", "end_header"]
    lines += [f"{x:.7f} {y:.7f} {z:.7f}" for x, y, z in verts]
    lines += [f"3 {a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
