"""Writes the `arm7` test robot: a generic 7-DOF arm (KUKA-iiwa-like joint
layout, but not its geometry) described by a standard URDF whose links are
binary STL meshes found through `package://arm7_description/...`, and a rig
with a camera fixed in the world. amb uses it to check that nothing is tuned
to the built-in BERT rig. Run from this folder: `python3 make_arm7.py`
(standard library only); the outputs are committed."""
import math
import os
import struct

PKG = "arm7_description"
os.makedirs(os.path.join(PKG, "meshes"), exist_ok=True)


def write_stl(path, tris):
    with open(path, "wb") as f:
        f.write(b"arm7 binary STL".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for a, b, c in tris:
            f.write(struct.pack("<3f", 0.0, 0.0, 0.0))
            for v in (a, b, c):
                f.write(struct.pack("<3f", *v))
            f.write(b"\0\0")


def cylinder(r0, r1, z0, z1, n=20, x=0.0, y=0.0):
    """A closed tapered cylinder along z (radius r0 at z0, r1 at z1)."""
    tris = []
    ring = lambda r, z, i: (x + r * math.cos(2 * math.pi * i / n), y + r * math.sin(2 * math.pi * i / n), z)
    for i in range(n):
        j = (i + 1) % n
        a, b = ring(r0, z0, i), ring(r0, z0, j)
        c, d = ring(r1, z1, i), ring(r1, z1, j)
        tris += [(a, b, d), (a, d, c), ((x, y, z0), b, a), ((x, y, z1), c, d)]
    return tris


def box(cx, cy, cz, sx, sy, sz):
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    v = [(cx + dx * hx, cy + dy * hy, cz + dz * hz) for dx in (-1, 1) for dy in (-1, 1) for dz in (-1, 1)]
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tris = []
    for a, b, c, d in faces:
        tris += [(v[a], v[b], v[c]), (v[a], v[c], v[d])]
    return tris


# Link lengths (m) between joint origins along z at the zero pose (candle).
lengths = [0.34, 0.0, 0.40, 0.0, 0.39, 0.0, 0.10]
radii = [0.075, 0.07, 0.065, 0.06, 0.055, 0.05, 0.045]
meshes = {}
meshes["base"] = cylinder(0.10, 0.09, 0.0, 0.12)
for i in range(7):
    r = radii[i]
    seg = max(lengths[i], 0.12)
    meshes[f"link{i + 1}"] = cylinder(r, r * 0.9, 0.02, seg - 0.02)
# The tool: a flange, a palm block off-centre, two fingers of unequal length
# and a sensor bump on one side, so it has no symmetry about the last axis.
tool = cylinder(0.04, 0.04, 0.0, 0.02)
tool += box(0.01, 0.0, 0.06, 0.09, 0.05, 0.08)
tool += box(0.04, 0.0, 0.14, 0.014, 0.03, 0.08)
tool += box(-0.03, 0.0, 0.125, 0.014, 0.03, 0.05)
tool += box(0.0, 0.035, 0.05, 0.03, 0.02, 0.03)
meshes["tool"] = tool
for name, tris in meshes.items():
    write_stl(os.path.join(PKG, "meshes", f"{name}.stl"), tris)

axes = ["0 0 1", "0 1 0", "0 0 1", "0 -1 0", "0 0 1", "0 1 0", "0 0 1"]
limits = [170, 120, 170, 120, 170, 120, 175]
links = ["base"] + [f"link{i + 1}" for i in range(7)] + ["tool"]
colours = ["0.3 0.3 0.35 1"] + ["0.9 0.5 0.1 1", "0.85 0.85 0.85 1"] * 4
urdf = ['<?xml version="1.0"?>', '<robot name="arm7">']
for k, name in enumerate(links):
    mesh = f"package://{PKG}/meshes/{name}.stl"
    urdf.append(f'  <link name="{name}">\n    <visual><geometry><mesh filename="{mesh}"/></geometry>'
                f'<material name="m{k}"><color rgba="{colours[k % len(colours)]}"/></material></visual>\n'
                f'    <collision><geometry><mesh filename="{mesh}"/></geometry></collision>\n  </link>')
z = 0.12
for i in range(7):
    parent, child = links[i], links[i + 1]
    offset = 0.12 if i == 0 else max(lengths[i - 1], 0.12)
    # The zero pose bends 90° at joint 4, so the forearm points at the camera.
    rpy = "0 1.5708 0" if i == 3 else "0 0 0"
    lim = math.radians(limits[i])
    urdf.append(f'  <joint name="joint{i + 1}" type="revolute">\n    <parent link="{parent}"/><child link="{child}"/>\n'
                f'    <origin xyz="0 0 {offset:.3f}" rpy="{rpy}"/><axis xyz="{axes[i]}"/>\n'
                f'    <limit lower="{-lim:.5f}" upper="{lim:.5f}" effort="100" velocity="1.5"/>\n  </joint>')
urdf.append('  <joint name="tool_joint" type="fixed">\n    <parent link="link7"/><child link="tool"/>\n'
            '    <origin xyz="0 0 0.12"/>\n  </joint>')
urdf.append("</robot>\n")
os.makedirs(os.path.join(PKG, "urdf"), exist_ok=True)
with open(os.path.join(PKG, "urdf", "arm7.urdf"), "w") as f:
    f.write("\n".join(urdf))


# The rig: a camera on a tripod in front of the arm, looking at the tool.
def sub(a, b): return [x - y for x, y in zip(a, b)]
def cross(a, b): return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
def unit(a):
    n = math.sqrt(sum(x * x for x in a))
    return [x / n for x in a]
eye, target = [1.6, 0.35, 1.3], [0.9, 0.0, 0.98]
zc = unit(sub(target, eye))            # optical axis
xc = unit(cross(zc, [0.0, 0.0, 1.0]))  # image right
yc = cross(zc, xc)                     # image down
R = [[xc[r], yc[r], zc[r]] for r in range(3)]  # columns are the camera axes
pitch = -math.asin(R[2][0])
roll = math.atan2(R[2][1], R[2][2])
yaw = math.atan2(R[1][0], R[0][0])
rig = f"""# A generic 7-DOF arm with STL meshes found through package:// paths and a
# camera fixed in the world: amb's check that nothing is tuned to the
# built-in rig. Written by make_arm7.py. Format: docs/RIG.md.
name = "arm7"
urdf = "arm7_description/urdf/arm7.urdf"
package_paths = ["."]
hand_link = "tool"

[camera]
link = "world"
xyz = [{eye[0]}, {eye[1]}, {eye[2]}]
rpy_deg = [{math.degrees(roll):.4f}, {math.degrees(pitch):.4f}, {math.degrees(yaw):.4f}]
"""
for i in range(7):
    rig += f"\n[[joints]]\nname = \"joint{i + 1}\"\n"
rig += """
[scene]
floor_height = 0.0
distractor = true
distractor_centre = [-0.5, 0.0, 1.0]
distractor_amplitude = 0.4

[[scene.objects]]   # a backdrop behind the arm
size = [0.05, 4.0, 3.0]
xyz = [-0.9, 0.0, 1.5]
colour = [0.7, 0.72, 0.75]
"""
with open("rig.toml", "w") as f:
    f.write(rig)
