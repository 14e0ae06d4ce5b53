"""Peer for benches/render.rs: the same part rendered by pyrender offscreen (EGL or OSMesa),
same mesh, resolution and intrinsics, metallic-roughness material, writing rgb jpg + mask png +
pose npy per image. Prints `pyrender images_per_s=<float> images_per_s_with_setup=<float>
platform=<name>`: the first times the render-and-write loop, the second also the scene and
renderer set-up (EGL context, mesh upload), as simrig's total does.
"""
import math
import os
import sys
import tempfile
import time

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
import numpy as np
import pyrender
import trimesh
from PIL import Image

mesh_path, n = sys.argv[1], int(sys.argv[2])
t_setup = time.perf_counter()
W, H, F = 640, 480, 900.0
tm = trimesh.load(mesh_path)
material = pyrender.MetallicRoughnessMaterial(baseColorFactor=[0.91, 0.78, 0.42, 1.0], metallicFactor=1.0, roughnessFactor=0.3)
scene = pyrender.Scene(bg_color=[1.0, 1.0, 1.0, 1.0], ambient_light=[0.3, 0.3, 0.3])
node = scene.add(pyrender.Mesh.from_trimesh(tm, material=material))
cam = pyrender.IntrinsicsCamera(fx=F, fy=F, cx=319.5, cy=239.5, znear=0.01, zfar=20.0)
cam_node = scene.add(cam)
scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=3.0))
r = pyrender.OffscreenRenderer(W, H)
rng = np.random.default_rng(7)
out = tempfile.mkdtemp()
for sub in ("rgb", "mask", "pose"):
    os.makedirs(os.path.join(out, sub))


def look_at(eye, target):
    z = target - eye
    z /= np.linalg.norm(z)  # OpenCV forward
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    cv = np.eye(4)
    cv[:3, 0], cv[:3, 1], cv[:3, 2], cv[:3, 3] = x, y, z, eye
    gl = cv.copy()
    gl[:3, 1], gl[:3, 2] = -y, -z  # pyrender cameras look down -z with y up
    return cv, gl


t0 = time.perf_counter()
for i in range(n):
    rr, el, az = rng.uniform(0.12, 0.3), rng.uniform(0.2, 1.4), rng.uniform(0, 2 * math.pi)
    eye = np.array([rr * math.cos(el) * math.cos(az), rr * math.cos(el) * math.sin(az), 0.017 + rr * math.sin(el)])
    cv, gl = look_at(eye, np.array([0, 0, 0.017]))
    scene.set_pose(cam_node, gl)
    color, depth = r.render(scene)
    seg, _ = r.render(scene, flags=pyrender.RenderFlags.SEG, seg_node_map={node: (255, 255, 255)})
    Image.fromarray(color).save(os.path.join(out, "rgb", f"{i}.jpg"), quality=95)
    Image.fromarray(seg[:, :, 0]).save(os.path.join(out, "mask", f"{i}.png"))
    np.save(os.path.join(out, "pose", f"pose{i}.npy"), np.linalg.inv(cv)[:3, :])
t1 = time.perf_counter()
r.delete()
print(f"pyrender images_per_s={n / (t1 - t0):.2f} images_per_s_with_setup={n / (t1 - t_setup):.2f} platform={os.environ['PYOPENGL_PLATFORM']}")
