#!/usr/bin/env python3
"""Reproducibly generate simrig's bundled assets (stdlib only, deterministic output).

    python3 scripts/gen_assets.py          # rewrites sim/robots/simrig_arm and sim/parts/brass_bushing

The arm is a 6-DoF industrial arm with a spherical wrist and UR5-class reach and masses
(upper arm 0.425 m, forearm + wrist 0.392 m, link masses from the UR5 datasheet), carrying a
parallel-jaw gripper with two prismatic fingers. Collision geometry is primitives (fast and robust
contacts); visual geometry is binary STL meshes written here. The part is a flanged brass bushing,
22 mm flange diameter, revolved with 48 segments and a through bore.
"""
import math
import os
import struct

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), ".."))
ARM = os.path.join(ROOT, "sim", "robots", "simrig_arm")
PART = os.path.join(ROOT, "sim", "parts", "brass_bushing")


def write_stl(path, tris, name):
    """Binary STL, little endian, normals from the winding (counter-clockwise = outward)."""
    with open(path, "wb") as f:
        f.write(name.encode().ljust(80, b"\0")[:80])
        f.write(struct.pack("<I", len(tris)))
        for a, b, c in tris:
            u = [b[i] - a[i] for i in range(3)]
            v = [c[i] - a[i] for i in range(3)]
            n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
            ln = math.sqrt(sum(x * x for x in n)) or 1.0
            f.write(struct.pack("<3f", *[x / ln for x in n]))
            for p in (a, b, c):
                f.write(struct.pack("<3f", *p))
            f.write(b"\0\0")


def revolve(profile, segments):
    """Closed surface of revolution about z from a closed (r, z) polyline given counter-clockwise
    in the (r, z) half plane, so the faces point outward."""
    tris = []
    n = len(profile)
    for s in range(segments):
        a0 = 2 * math.pi * s / segments
        a1 = 2 * math.pi * (s + 1) / segments
        for k in range(n):
            r0, z0 = profile[k]
            r1, z1 = profile[(k + 1) % n]
            p00 = (r0 * math.cos(a0), r0 * math.sin(a0), z0)
            p01 = (r0 * math.cos(a1), r0 * math.sin(a1), z0)
            p10 = (r1 * math.cos(a0), r1 * math.sin(a0), z1)
            p11 = (r1 * math.cos(a1), r1 * math.sin(a1), z1)
            if r0 > 0 and r1 > 0:
                tris.append((p00, p11, p10))
                tris.append((p00, p01, p11))
            elif r0 > 0:
                tris.append((p00, p01, p10))
            elif r1 > 0:
                tris.append((p00, p11, p10))
    return [tuple(tuple(round(c, 7) for c in p) for p in t) for t in tris]


def cylinder_mesh(r, z0, z1, segments=32):
    return revolve([(0.0, z0), (r, z0), (r, z1), (0.0, z1)], segments)


def box_mesh(sx, sy, sz, cx=0.0, cy=0.0, cz=0.0):
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    v = [(cx + x * hx, cy + y * hy, cz + z * hz) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    idx = lambda x, y, z: ((x > 0) << 2) | ((y > 0) << 1) | (z > 0)
    faces = []
    for axis in range(3):
        for sign in (-1, 1):
            quad = []
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                c = [0, 0, 0]
                c[axis] = sign
                c[(axis + 1) % 3] = a
                c[(axis + 2) % 3] = b
                quad.append(v[idx(*c)])
            if sign < 0:
                quad.reverse()
            faces.append((quad[0], quad[1], quad[2]))
            faces.append((quad[0], quad[2], quad[3]))
    return faces


def cyl_inertia(m, r, h):
    ixx = m * (3 * r * r + h * h) / 12
    return ixx, ixx, m * r * r / 2


def box_inertia(m, sx, sy, sz):
    return m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12


# name, parent, joint, joint type, origin z, axis, limits, effort, velocity, mass, cylinder (r, z0, z1)
LINKS = [
    ("shoulder_link", "base_link", "shoulder_pan_joint", (0, 0, 0.089), (0, 0, 1), 6.2832, 150.0, 3.15, 3.7, (0.06, -0.02, 0.07)),
    ("upper_arm_link", "shoulder_link", "shoulder_lift_joint", (0, 0, 0.07), (0, 1, 0), 3.1416, 150.0, 3.15, 8.393, (0.05, 0.0, 0.425)),
    ("forearm_link", "upper_arm_link", "elbow_joint", (0, 0, 0.425), (0, 1, 0), 2.8, 150.0, 3.15, 2.275, (0.04, 0.0, 0.15)),
    ("wrist_1_link", "forearm_link", "forearm_roll_joint", (0, 0, 0.15), (0, 0, 1), 6.2832, 28.0, 3.2, 1.219, (0.035, 0.0, 0.242)),
    ("wrist_2_link", "wrist_1_link", "wrist_pitch_joint", (0, 0, 0.242), (0, 1, 0), 2.2, 28.0, 3.2, 1.219, (0.035, 0.0, 0.095)),
    ("flange_link", "wrist_2_link", "flange_roll_joint", (0, 0, 0.095), (0, 0, 1), 6.2832, 28.0, 3.2, 0.1879, (0.032, 0.0, 0.02)),
]

FINGER = dict(size=(0.02, 0.012, 0.03), mass=0.05, travel=0.045, effort=40.0, velocity=0.15)
GRIPPER_BASE_Z = 0.02     # gripper base sits on the flange
FINGER_Z = 0.04           # finger joint origins above the gripper base
TCP_Z = FINGER_Z + FINGER["size"][2] / 2  # tool centre point: centre of the finger pads


def f(x):
    return ("%.6f" % x).rstrip("0").rstrip(".") if x != 0 else "0"


def vec(v):
    return " ".join(f(x) for x in v)


def inertial(m, com, i):
    return (f'    <inertial>\n      <origin xyz="{vec(com)}" rpy="0 0 0"/>\n      <mass value="{f(m)}"/>\n'
            f'      <inertia ixx="{i[0]:.6g}" ixy="0" ixz="0" iyy="{i[1]:.6g}" iyz="0" izz="{i[2]:.6g}"/>\n    </inertial>\n')


def link_xml(name, m, com, inertia, visual_mesh, collisions):
    out = f'  <link name="{name}">\n' + inertial(m, com, inertia)
    out += (f'    <visual>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n      <geometry><mesh filename="meshes/{visual_mesh}"/></geometry>\n'
            f'      <material name="{ "grey" if "finger" not in name else "black"}"/>\n    </visual>\n')
    for origin, geom in collisions:
        out += f'    <collision>\n      <origin xyz="{vec(origin)}" rpy="0 0 0"/>\n      <geometry>{geom}</geometry>\n    </collision>\n'
    return out + "  </link>\n"


def joint_xml(name, jtype, parent, child, origin, axis=None, lower=0, upper=0, effort=0, velocity=0):
    out = f'  <joint name="{name}" type="{jtype}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    out += f'    <origin xyz="{vec(origin)}" rpy="0 0 0"/>\n'
    if axis is not None:
        out += f'    <axis xyz="{vec(axis)}"/>\n'
        out += f'    <limit lower="{f(lower)}" upper="{f(upper)}" effort="{f(effort)}" velocity="{f(velocity)}"/>\n'
        out += '    <dynamics damping="0.5" friction="0"/>\n'
    return out + "  </joint>\n"


def gen_arm():
    os.makedirs(os.path.join(ARM, "meshes"), exist_ok=True)
    xml = ['<?xml version="1.0"?>\n<!-- Generated by scripts/gen_assets.py: do not edit by hand. -->\n',
           '<robot name="simrig_arm">\n',
           '  <material name="grey"><color rgba="0.75 0.77 0.8 1"/></material>\n',
           '  <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>\n']
    base = (0.075, 0.0, 0.089)
    write_stl(os.path.join(ARM, "meshes", "base_link.stl"), cylinder_mesh(*base), "base_link")
    xml.append(link_xml("base_link", 4.0, (0, 0, 0.0445), cyl_inertia(4.0, 0.075, 0.089), "base_link.stl",
                        [((0, 0, 0.0445), f'<cylinder radius="0.075" length="0.089"/>')]))
    for name, parent, joint, origin, axis, lim, effort, vel, m, (r, z0, z1) in LINKS:
        h = z1 - z0
        write_stl(os.path.join(ARM, "meshes", f"{name}.stl"), cylinder_mesh(r, z0, z1), name)
        xml.append(link_xml(name, m, (0, 0, (z0 + z1) / 2), cyl_inertia(m, r, h), f"{name}.stl",
                            [((0, 0, (z0 + z1) / 2), f'<cylinder radius="{f(r)}" length="{f(h)}"/>')]))
        xml.append(joint_xml(joint, "revolute", parent, name, origin, axis, -lim, lim, effort, vel))
    # Gripper: a hand body with two prismatic fingers opening along its y axis.
    gb = (0.05, 0.10, 0.04)
    write_stl(os.path.join(ARM, "meshes", "gripper_base.stl"), box_mesh(*gb, cz=gb[2] / 2), "gripper_base")
    xml.append(link_xml("gripper_base", 0.6, (0, 0, gb[2] / 2), box_inertia(0.6, *gb), "gripper_base.stl",
                        [((0, 0, gb[2] / 2), f'<box size="{vec(gb)}"/>')]))
    xml.append(joint_xml("gripper_mount", "fixed", "flange_link", "gripper_base", (0, 0, GRIPPER_BASE_Z)))
    sx, sy, sz = FINGER["size"]
    for side, sign in (("left", 1), ("right", -1)):
        name = f"finger_{side}"
        centre = (0, sign * sy / 2, sz / 2)
        write_stl(os.path.join(ARM, "meshes", f"{name}.stl"), box_mesh(sx, sy, sz, *centre), name)
        xml.append(link_xml(name, FINGER["mass"], centre, box_inertia(FINGER["mass"], sx, sy, sz), f"{name}.stl",
                            [(centre, f'<box size="{vec(FINGER["size"])}"/>')]))
        xml.append(joint_xml(f"{name}_joint", "prismatic", "gripper_base", name, (0, 0, FINGER_Z), (0, sign, 0),
                             0.0, FINGER["travel"], FINGER["effort"], FINGER["velocity"]))
    xml.append('  <link name="tcp"/>\n')
    xml.append(joint_xml("tcp_joint", "fixed", "gripper_base", "tcp", (0, 0, TCP_Z)))
    xml.append("</robot>\n")
    with open(os.path.join(ARM, "simrig_arm.urdf"), "w") as fh:
        fh.write("".join(xml))


def gen_part():
    os.makedirs(PART, exist_ok=True)
    r_flange, t_flange = 0.011, 0.004
    r_shank, h_total = 0.008, 0.034
    r_bore = 0.004
    chamfer = 0.0008
    # (r, z) profile counter-clockwise (outward normals): bore wall, bottom, flange, shank, top.
    profile = [
        (r_bore, h_total), (r_bore, 0.0),
        (r_flange - chamfer, 0.0), (r_flange, chamfer), (r_flange, t_flange),
        (r_shank, t_flange), (r_shank, h_total - chamfer), (r_shank - chamfer, h_total),
    ]
    write_stl(os.path.join(PART, "bushing.stl"), revolve(profile, 48), "brass_bushing")


NUT = os.path.join(ROOT, "sim", "parts", "steel_hex_nut")
BRACKET = os.path.join(ROOT, "sim", "parts", "aluminium_l_bracket")


def ring_angles(segments, corners=()):
    """Angles of a ring of `segments` points, with the `corners` angles added (sorted, unique)."""
    a = {round(2 * math.pi * k / segments, 12) for k in range(segments)}
    a |= {round(c % (2 * math.pi), 12) for c in corners}
    return sorted(a)


def annulus_prism(r_in, r_out, z0, z1, angles):
    """A prism between an inner circle of radius r_in and an outer outline r_out(angle), both
    sampled at `angles` (so the rings pair up), from z0 to z1: top, bottom, outer and bore walls,
    faces outward."""
    n = len(angles)
    inner = [(r_in * math.cos(a), r_in * math.sin(a)) for a in angles]
    outer = [(r_out(a) * math.cos(a), r_out(a) * math.sin(a)) for a in angles]
    tris = []
    for k in range(n):
        i0, i1 = inner[k], inner[(k + 1) % n]
        o0, o1 = outer[k], outer[(k + 1) % n]
        top = lambda p: (p[0], p[1], z1)
        bot = lambda p: (p[0], p[1], z0)
        tris += [(top(i0), top(o0), top(o1)), (top(i0), top(o1), top(i1))]      # top, +z
        tris += [(bot(i0), bot(o1), bot(o0)), (bot(i0), bot(i1), bot(o1))]      # bottom, -z
        tris += [(bot(o0), bot(o1), top(o1)), (bot(o0), top(o1), top(o0))]      # outer wall
        tris += [(bot(i0), top(i1), bot(i1)), (bot(i0), top(i0), top(i1))]      # bore wall
    return tris


def mm(tris):
    """Metres to millimetres, as a CAD tool exports."""
    return [tuple(tuple(round(c * 1000.0, 5) for c in p) for p in t) for t in tris]


def gen_nut():
    """An ISO 4032 M12 hexagon nut: 18 mm across flats, 10.8 mm thick, a 10.4 mm bore (the
    thread's mean diameter), exported in millimetres (binary STL). Corners at 0°, 60°, ..."""
    os.makedirs(NUT, exist_ok=True)
    apothem, thickness, r_bore = 0.009, 0.0108, 0.0052

    def r_hex(a):
        # Flats face 30°, 90°, ...: the distance to the flat nearest the angle.
        flat = math.pi / 6 + math.pi / 3 * math.floor(a / (math.pi / 3))
        return apothem / math.cos(a - flat)

    angles = ring_angles(48, [k * math.pi / 3 for k in range(6)])
    write_stl(os.path.join(NUT, "hex_nut_mm.stl"), mm(annulus_prism(r_bore, r_hex, 0.0, thickness, angles)), "steel_hex_nut")


def square_cell(cx, cy, half, hole, z0, z1, segments=32, skip_sides=()):
    """A square cell (centre cx, cy, half side `half`) of a plate from z0 to z1, with a round hole
    of radius `hole` at its centre (0: none). Its outline is sampled at the ring's angles, so two
    cells side by side share their edge's points. Side walls are left out on `skip_sides` (any of
    "+x", "-x", "+y", "-y"), where the plate continues. Faces outward."""
    angles = ring_angles(segments, [math.pi / 4 + k * math.pi / 2 for k in range(4)])

    def r_square(a):
        return half / max(abs(math.cos(a)), abs(math.sin(a)))

    def side(a):
        c, s_ = math.cos(a), math.sin(a)
        return ("+x" if c > 0 else "-x") if abs(c) >= abs(s_) else ("+y" if s_ > 0 else "-y")

    n = len(angles)
    out = [(cx + r_square(a) * math.cos(a), cy + r_square(a) * math.sin(a)) for a in angles]
    tris = []
    top = lambda p: (p[0], p[1], z1)
    bot = lambda p: (p[0], p[1], z0)
    for k in range(n):
        o0, o1 = out[k], out[(k + 1) % n]
        mid = (angles[k] + (angles[(k + 1) % n] if k + 1 < n else 2 * math.pi)) / 2
        if hole > 0:
            i0 = (cx + hole * math.cos(angles[k]), cy + hole * math.sin(angles[k]))
            i1 = (cx + hole * math.cos(angles[(k + 1) % n]), cy + hole * math.sin(angles[(k + 1) % n]))
            tris += [(top(i0), top(o0), top(o1)), (top(i0), top(o1), top(i1))]
            tris += [(bot(i0), bot(o1), bot(o0)), (bot(i0), bot(i1), bot(o1))]
            tris += [(bot(i0), top(i1), bot(i1)), (bot(i0), top(i0), top(i1))]
        else:
            c = (cx, cy)
            tris += [(top(c), top(o0), top(o1)), (bot(c), bot(o1), bot(o0))]
        if side(mid) not in skip_sides:
            tris += [(bot(o0), bot(o1), top(o1)), (bot(o0), top(o1), top(o0))]
    return tris, [p for p in out]


def gen_bracket():
    """An aluminium angle bracket: a 40 x 20 x 3 mm base with two 5.5 mm holes (M5 clearance)
    and a 3 mm upright 25 mm tall along its back edge; no symmetry, concave. Exported in
    millimetres as binary PLY (the BOP model format), origin at the centre of its footprint."""
    os.makedirs(BRACKET, exist_ok=True)
    t, length, depth, height, r_hole = 0.003, 0.040, 0.020, 0.025, 0.00275
    y0 = -(depth + t) / 2            # the footprint's front edge, so it is centred on y
    yb = y0 + depth                  # where the base meets the upright
    half = depth / 2
    tris, outlines = [], []
    for cx in (-length / 4, length / 4):
        skip = ["+y", "+x" if cx < 0 else "-x"]
        cell, outline = square_cell(cx, y0 + half, half, r_hole, 0.0, t, skip_sides=skip)
        tris += cell
        outlines += outline
    # The points along the seam between base and upright (y = yb), left to right.
    xs = sorted({round(p[0], 12) for p in outlines if abs(p[1] - yb) < 1e-12})
    yt = yb + t
    # Upright: bottom (z = 0) and front (y = yb, above the base) carry the seam's points.
    for a, b in zip(xs, xs[1:]):
        apex = -length / 2 if b <= 0 else length / 2
        tris.append(((a, yb, 0.0), (apex, yt, 0.0), (b, yb, 0.0)))                    # bottom, -z
        tris.append(((a, yb, t), (b, yb, t), (apex, yb, height)))                       # front, -y
    tris.append(((-length / 2, yt, 0.0), (length / 2, yt, 0.0), (0.0, yb, 0.0)))
    tris.append(((-length / 2, yb, height), (0.0, yb, t), (length / 2, yb, height)))
    X0, X1 = -length / 2, length / 2
    tris += [((X0, yt, 0), (X1, yt, height), (X1, yt, 0)), ((X0, yt, 0), (X0, yt, height), (X1, yt, height))]  # back
    tris += [((X0, yb, height), (X1, yb, height), (X1, yt, height)), ((X0, yb, height), (X1, yt, height), (X0, yt, height))]  # top
    for x, sgn in ((X0, -1), (X1, 1)):
        # End faces of the upright: the seam's corner (yb, t) is a vertex of the base's end wall.
        fan = [((x, yt, 0.0), (x, yt, height), (x, yb, height)), ((x, yt, 0.0), (x, yb, height), (x, yb, t)),
               ((x, yt, 0.0), (x, yb, t), (x, yb, 0.0))]
        for tri in fan:
            tris.append(tri if sgn > 0 else (tri[0], tri[2], tri[1]))
    write_ply(os.path.join(BRACKET, "l_bracket_mm.ply"), mm(tris))


def write_ply(path, tris):
    """Binary little-endian PLY with welded vertices and triangle faces."""
    index, verts, faces = {}, [], []
    for t in tris:
        f = []
        for p in t:
            if p not in index:
                index[p] = len(verts)
                verts.append(p)
            f.append(index[p])
        faces.append(f)
    header = ("ply\nformat binary_little_endian 1.0\ncomment simrig scripts/gen_assets.py (mm)\n"
              f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
              f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as fh:
        fh.write(header.encode())
        for v in verts:
            fh.write(struct.pack("<3f", *v))
        for f in faces:
            fh.write(struct.pack("<B3i", 3, *f))


if __name__ == "__main__":
    gen_arm()
    gen_part()
    gen_nut()
    gen_bracket()
    print("wrote", ARM, PART, NUT, "and", BRACKET)
