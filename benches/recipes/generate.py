#!/usr/bin/env python3
"""Writes the benchmark recipes of this folder that are too long to write by
hand: the configurations of the speed table (README, "Speed"), the same as the
criterion benchmarks' (crates/spacewarp/benches/). Run from anywhere:
`python3 benches/recipes/generate.py`."""

import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def fmt(v):
    return "[" + ", ".join(f"{x:.6f}" for x in v) + "]"


def rows(vs):
    return "[\n" + "".join(f"    {fmt(v)},\n" for v in vs) + "]"


def sphere(lat, lon):
    """A UV sphere of radius 1: 2·lon·(lat − 1) triangles."""
    v = [(0.0, 0.0, 1.0)]
    for i in range(1, lat):
        th = math.pi * i / lat
        for j in range(lon):
            ph = 2 * math.pi * j / lon
            v.append((math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)))
    v.append((0.0, 0.0, -1.0))
    last = len(v) - 1

    def at(i, j):
        return 1 + (i - 1) * lon + j % lon

    f = []
    for j in range(lon):
        f.append((0, at(1, j), at(1, j + 1)))
        f.append((last, at(lat - 1, j + 1), at(lat - 1, j)))
    for i in range(1, lat - 1):
        for j in range(lon):
            f.append((at(i, j), at(i + 1, j), at(i + 1, j + 1)))
            f.append((at(i, j), at(i + 1, j + 1), at(i, j + 1)))
    return v, f


def faces(fs):
    return "[" + ", ".join(f"[{a}, {b}, {c}]" for a, b, c in fs) + "]"


def write(name, text):
    with open(os.path.join(HERE, name), "w", encoding="utf-8") as out:
        out.write(text)


v, f = sphere(13, 20)
inflated = [(x * (1 + 0.2 * max(z, 0)), y * (1 + 0.2 * max(z, 0)), z * (1 + 0.2 * max(z, 0))) for x, y, z in v]
write(
    "surface_axial_480.toml",
    "# Axial deformation along a surface (survey §2.2.2): the 480-triangle sphere of\n"
    "# radius 1 inflated at its top; every point of the cloud is attached to its\n"
    "# closest triangle. Written by generate.py.\n"
    f'[[deform]]\nkind = "surface_axial"\nvertices = {rows(v)}\nfaces = {faces(f)}\ndeformed = {rows(inflated)}\n',
)
posed = [(x, y, z + 0.3 * max(z, 0)) for x, y, z in v]
write(
    "soffd_480.toml",
    "# SOFFD (survey §2.3.1, eq. 20-21): the 480-patch sphere of radius 1 as the\n"
    "# reference, its top stretched up as the driver; every point weighs every\n"
    "# patch. Written by generate.py.\n"
    f'[[deform]]\nkind = "soffd"\nexponent = 4.0\nradius = 0.2\nvertices = {rows(v)}\nfaces = {faces(f)}\n'
    f"driver = {rows(posed)}\n",
)

# Wires: 10 Catmull-Rom wires of 6 points over the unit sphere, radius 0.35, lifted by 15 %.
text = (
    "# Wires (survey §2.5.5): 10 Catmull-Rom wires of 6 points over the unit\n"
    "# sphere, radius 0.35, each lifted by 15 %, blended by influence (m = 2).\n"
    '# Written by generate.py.\n[[deform]]\nkind = "wires"\nblending = "influence"\nm = 2.0\n'
)
for i in range(10):
    a = i / 10 * 2 * math.pi
    axis = (math.cos(a), math.sin(a), 0.3)
    n = math.sqrt(sum(c * c for c in axis))
    axis = tuple(c / n for c in axis)
    # Any unit vector orthogonal to the axis.
    side = (-axis[1], axis[0], 0.0)
    n = math.sqrt(sum(c * c for c in side))
    side = tuple(c / n for c in side)
    pts = []
    for k in range(6):
        t = (k / 5 - 0.5) * 1.2
        p = tuple(axis[c] * math.cos(t) + side[c] * math.sin(t) for c in range(3))
        n = math.sqrt(sum(c * c for c in p))
        pts.append(tuple(c / n for c in p))
    moved = [tuple(c * 1.15 for c in p) for p in pts]
    text += (
        f'\n[[deform.wires]]\nreference = {rows(pts)}\nwire = {rows(moved)}\n'
        "radius = 0.35\nscale = 1.0\n"
    )
write("wires_10.toml", text)

# DFFD: 100 control points scattered in [-1, 1]³ (the cloud's own sequence), every one moved.
def cloud(n):
    out = []
    for i in range(n):
        u = ((i * 0.754877666) % 1.0, (i * 0.569840291) % 1.0, (i * 0.3624374) % 1.0)
        out.append(tuple(2 * c - 1 for c in u))
    return out


controls = cloud(101)[1:]
vectors = [(0.1 * y, -0.1 * x, 0.1 * z * z) for x, y, z in controls]
for continuity in ("c0", "c1"):
    write(
        f"dffd_100_{continuity}.toml",
        f"# DFFD (survey §2.5.3, eq. 43): 100 control points scattered in [-1, 1]³,\n"
        f"# every one moved; {continuity.upper()} interpolation. Written by generate.py.\n"
        f'[[deform]]\nkind = "dffd"\ncontinuity = "{continuity}"\npoints = {rows(controls)}\n'
        f"displacements = {rows(vectors)}\n",
    )

# scodef: 50 constraints on the unit sphere, radius 1 (every one reaching most points) and 0.3.
for radius, name in ((1.0, "r1"), (0.3, "r03")):
    rows_ = []
    for i in range(50):
        t = float(i)
        p = (math.sin(t * 1.3), math.cos(t * 0.7), math.sin(t * 2.1))
        n = math.sqrt(sum(c * c for c in p))
        p = tuple(c / n for c in p) if n > 0 else (0.0, 0.0, 1.0)
        v = (math.cos(t * 0.5) * 0.05, math.sin(t * 1.9) * 0.05, math.cos(t * 0.3) * 0.05)
        rows_.append(p + v + (radius,))
    write(
        f"scodef_50_{name}.toml",
        f"# scodef (survey §2.5.2, eq. 39-42): 50 constraints on the unit sphere, radius {radius};\n"
        "# the solve of eq. 42 happens when the recipe is built. Written by generate.py.\n"
        f'[[deform]]\nkind = "scodef"\nconstraints = [\n'
        + "".join(f"    {fmt(r)},\n" for r in rows_)
        + "]\n",
    )

# RBF: PyGeM's benchmark configuration (peers/pygem/README.md): 50 control points in [0, 1]³
# (the cloud's sequence mapped there), each moved by up to 0.05, radius 0.5; gaussian and thin plate.
originals = [tuple(0.5 * (c + 1) for c in p) for p in cloud(151)[101:]]
moved = [(x + 0.05 * math.sin(3 * y), y - 0.05 * math.cos(2 * z), z + 0.05 * math.sin(5 * x)) for x, y, z in originals]
for kernel, name in (("gaussian_spline", "gaussian"), ("thin_plate_spline", "thin_plate")):
    write(
        f"rbf_50_{name}.toml",
        f"# RBF (PyGeM's, beside scodef in survey §2.5.2): 50 control points in [0, 1]³, each\n"
        f"# moved by up to 0.05, kernel {kernel}, radius 0.5 (PyGeM's benchmark configuration);\n"
        "# the solve happens when the recipe is built. Written by generate.py.\n"
        f'[[deform]]\nkind = "rbf"\nkernel = "{kernel}"\nradius = 0.5\noriginal = {rows(originals)}\n'
        f"deformed = {rows(moved)}\n",
    )
