# SPDX-License-Identifier: MIT
"""Place crease curves on a hand (or finger) from its skeleton, in Blender, and export them.

    blender -b --factory-startup --python clients/blender/place_wrinkle_curves.py -- \\
        --mesh mesh.obj --joints joints.json --rig finger --out configs/wrinkles/finger.json \\
        [--blend-out scene.blend]

Inputs are what ``handcast-deform --rig R --out mesh.obj --joints-out joints.json`` writes in
the bind pose: the rest mesh in rig space (metres), the joints' ``bind_world`` matrices (4x4
column-major, rig space), their WebXR ``role`` and ``parent``, and the rig's ``axes``. Joints
are found by their role (``index-finger-phalanx-proximal`` is ``mixamorig:RightHandIndex1`` on
a Mixamo rig), else by their name. Each joint's frame is the rig's own, not a convention: the
bone runs from the joint to its child (to the child's origin; a joint without a child uses the
rig's twist axis), the back of the finger is the rig's abduction axis in the joint's frame
(made perpendicular to the bone; the palm side is its opposite), and across the finger is
bone x back. For the WebXR hands (axes from their rig JSONs: bones along local -Z, back +Y)
that is within 2 degrees of local -Z / +Y; joints JSON without ``axes`` are read with those.

The mesh is loaded into Blender with the glTF importer's axis mapping, rig (x, y, z) ->
Blender (x, -z, y), exactly as an artist would see the asset after File > Import > glTF. The
curves are then built as Blender curve objects in collection "handcast-wrinkles" and written
with export_wrinkle_curves.py (axis "gltf"), which maps them back: the file is in rig space,
and this script checks that every exported point lies on the rig-space mesh (within 1 um).
``--blend-out`` saves the scene so the curves can be adjusted by hand and exported again.

Where the curves go (per joint; L_in / L_out = length of the phalanx before / after it)
    Each curve is an arc in the plane through a point of the bone axis, perpendicular to the
    bone (from the joint to its child). Each point is found by casting a ray from the axis point
    outward (BVH ray cast) at an angle around the side's direction (-Y palmar, +Y dorsal);
    rays that miss, leave the mesh through the inside of a face, or travel more than 1.4 x
    the central ray's distance (into a web or a gap between fingers) are skipped, and the
    arc is cut to its longest run of consecutive good rays (no chord across a gap), minus
    end points reached by a grazing ray (an end segment over 2.5 x the arc's median one).
    At the MCP the finger merges into the palm, so those arcs come out shorter (7-11 points).

    ======================  =========================================================
    MCP (phalanx-proximal)  palmar x1 at +0.25 L_out: the proximal digital crease sits
                            about a quarter of the way from the MCP toward the PIP
    thumb MCP               palmar x1 at +0.10 L_out (the thumb's crease is near the joint)
    PIP (intermediate)      palmar x2, 0.1 L_out apart (clamped to 2-3 mm), centred on the
                            joint (the middle digital crease is doubled);
                            dorsal x3, 0.07 L_out apart (clamped to 1.5-2 mm), centred
    DIP (distal)            palmar x1 at -0.04 L_in (the distal crease lies just
                            proximal to the joint); dorsal x2, 0.07 L_in apart (1.5-2 mm)
    thumb IP (distal)       palmar x1 at the joint; dorsal x2 as for a DIP (the IP is the
                            thumb's only interphalangeal joint and wrinkles dorsally alike)
    ======================  =========================================================

    Palmar arcs span -65..+65 degrees around -Y (13 points, every ~11 degrees): the crease
    wraps the palm side up to the sides of the finger. Dorsal arcs span -40..+40 degrees
    around +Y (9 points): knuckle wrinkles are short and stay on the back.

Parameters (scaled to the finger)
    k = r / 9 mm, where r is the finger's radius where the joint's curves of one side sit
    (median of 16 rays around the bone axis) and 9 mm is an adult index finger at the PIP;
    k is clamped to [0.75, 1.15].

    * palmar: width_m = 3.8 mm * k in [3, 4] mm, max_height_m = 1.1 mm * k in [0.8, 1.2] mm,
      r_min_m = 0.5 mm * k in [0.4, 0.6] mm. A flexion crease gathers the palmar skin of a
      band about 2 x width (7-8 mm, ~0.85 finger radius) across it. In the arc model
      (docs/algorithms.md#the-circular-arc-fold) that strip, l0 ~ 7.6 mm, folds to
      h ~ 1.0 mm at 5 % compression and ~ 1.4 mm at 10 %, so the 1.1 mm cap (~12 % of the
      radius: a deep but not cutting fold) only acts at strong flexion. The doubled PIP
      creases, 2-3 mm apart, overlap: at strong flexion they read as one deep fold.
    * dorsal: width_m = 3.0 mm * k in [3, 4] mm, max_height_m = 0.8 mm * k in [0.8, 1.2] mm,
      r_min_m as palmar. Knuckle wrinkles are shallower than creases: l0 ~ 6 mm reaches the
      0.8 mm cap at ~ 5 % compression, so they stay a texture on the knuckle rather than a
      ridge. Neighbours 1.5-2 mm apart overlap, and the Wires combination lets the strongest
      dominate.
    * R_min 0.5 mm: a fold cannot be much tighter than the skin is thick (about 1 mm). With
      the wrinkle job's arc (configs/wrinkles/README.md) R_min only acts above about
      0.43 x width_m (1.3-1.7 mm here), so at these values it is inert and the fold is
      bounded by max_height_m alone; raise r_min_m past that for lower, rounder folds.

    Values are rounded to 0.1 mm (width) and 0.01 mm (height, R_min). The file's defaults
    (scene custom properties, so the exporter writes them) are the k = 1 palmar values.
"""

import argparse
import json
import math
import os
import statistics
import sys

import bpy
from mathutils import Matrix, Vector
from mathutils.bvhtree import BVHTree

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import export_wrinkle_curves as exporter  # noqa: E402  (needs the path above)

COLLECTION = "handcast-wrinkles"

#: rig (glTF, Y-up) -> Blender (Z-up), as Blender's glTF importer does: (x, y, z) -> (x, -z, y).
RIG_TO_BLENDER = Matrix(((1.0, 0.0, 0.0, 0.0),
                         (0.0, 0.0, -1.0, 0.0),
                         (0.0, 1.0, 0.0, 0.0),
                         (0.0, 0.0, 0.0, 1.0)))

FINGERS = ("index", "middle", "ring", "pinky")

REFERENCE_RADIUS_M = 0.009
SCALE_RANGE = (0.75, 1.15)
#: side -> (parameter -> (value at k = 1, min, max, rounding step)), metres.
PARAMETERS = {
    "palmar": {"width_m": (0.0038, 0.003, 0.004, 1e-4),
               "max_height_m": (0.0011, 0.0008, 0.0012, 1e-5),
               "r_min_m": (0.0005, 0.0004, 0.0006, 1e-5)},
    "dorsal": {"width_m": (0.0030, 0.003, 0.004, 1e-4),
               "max_height_m": (0.0008, 0.0008, 0.0012, 1e-5),
               "r_min_m": (0.0005, 0.0004, 0.0006, 1e-5)},
}
#: side -> (half angle in degrees, points per arc, axis of the arc in the joint frame)
ARCS = {"palmar": (65.0, 13, -1.0), "dorsal": (40.0, 9, +1.0)}
MAX_RAY_M = 0.04      # no finger is thicker than 8 cm
ESCAPE_FACTOR = 1.4   # a hit this much farther than the central ray's left the finger
JUMP_FACTOR = 2.5     # an end segment this much longer than the arc's median one is dropped


def clamp(v, lo, hi):
    return max(lo, min(hi, v))


# --------------------------------------------------------------------------------------------
# Inputs.
# --------------------------------------------------------------------------------------------

def load_obj(path):
    """A Wavefront OBJ's vertex positions and faces (0-based), as written; 'f' entries may be
    v, v/vt, v//vn or v/vt/vn, negative indices count from the end."""
    verts, faces = [], []
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                verts.append(tuple(float(c) for c in parts[1:4]))
            elif parts[0] == "f":
                face = []
                for token in parts[1:]:
                    i = int(token.split("/")[0])
                    face.append(i - 1 if i > 0 else len(verts) + i)
                if len(face) < 3 or not all(0 <= i < len(verts) for i in face):
                    raise ValueError(f"{path}:{number}: bad face {line.strip()!r}")
                faces.append(face)
    if not verts or not faces:
        raise ValueError(f"{path}: no vertices or no faces")
    return verts, faces


#: The WebXR rigs' axes (configs/rigs/webxr-right.json), for joints JSON that give none.
WEBXR_AXES = {"flex": (-1.0, 0.0, 0.0), "abduction": (0.0, 1.0, 0.0), "twist": (0.0, 0.0, -1.0)}


def load_joints(path):
    """({role or name: Joint}, axes) from a handcast joints JSON (handcast-deform --joints-out).

    A Joint is (4x4 Matrix in rig space, its first child's Matrix or None, its own name)."""
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    entries = doc["joints"]
    matrices = []
    for entry in entries:
        m = entry["bind_world"]
        if len(m) != 16:
            raise ValueError(f"{path}: joint {entry['name']}: bind_world needs 16 numbers")
        matrices.append(Matrix([[m[c * 4 + r] for c in range(4)] for r in range(4)]))
    child = {}
    for i, entry in enumerate(entries):
        parent = entry.get("parent", -1)
        if parent >= 0 and parent not in child:
            child[parent] = i
    joints = {}
    for i, entry in enumerate(entries):
        key = entry.get("role") or entry["name"]
        joints[key] = (matrices[i], matrices[child[i]] if i in child else None, entry["name"])
    axes = {k: Vector(doc.get("axes", {}).get(k, v)).normalized() for k, v in WEBXR_AXES.items()}
    return joints, axes


def make_mesh_object(verts_rig, faces, name="rest-mesh"):
    """The rig-space mesh as a Blender object in Blender space (glTF importer's mapping)."""
    verts = [tuple(RIG_TO_BLENDER @ Vector(v)) for v in verts_rig]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.validate()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


# --------------------------------------------------------------------------------------------
# Joint frames and ray casting (all in Blender space).
# --------------------------------------------------------------------------------------------

class Frame:
    """A joint's bind frame in Blender space: origin, across (x), back (y), along the bone."""

    def __init__(self, joint, axes):
        rig_matrix, child_matrix, _ = joint
        m = RIG_TO_BLENDER @ rig_matrix
        rotation = m.to_3x3().normalized()
        self.origin = m.to_translation()
        bone = None
        if child_matrix is not None:
            bone = (RIG_TO_BLENDER @ child_matrix).to_translation() - self.origin
        if bone is None or bone.length < 1e-6:
            bone = rotation @ axes["twist"]
        self.bone = bone.normalized()
        back = rotation @ axes["abduction"]
        back = back - back.dot(self.bone) * self.bone
        if back.length < 1e-6:
            raise ValueError("the abduction axis runs along the bone: no back of the finger")
        self.y = back.normalized()
        self.x = self.bone.cross(self.y).normalized()


def cast_arc(bvh, frame, offset, side, half_angle_deg, count):
    """Surface points of an arc around the bone `offset` metres along it from the joint.

    Returns (points, skipped): points in Blender space in arc order (from -X to +X).
    """
    centre = frame.origin + frame.bone * offset
    axis = frame.y * ARCS[side][2]
    hits = []
    for i in range(count):
        angle = math.radians(-half_angle_deg + 2.0 * half_angle_deg * i / (count - 1))
        direction = (axis * math.cos(angle) + frame.x * math.sin(angle)).normalized()
        hits.append(ray_exit(bvh, centre, direction))
    distances = [h[1] for h in hits if h is not None]
    if not distances:
        return [], count
    # Compared with the central ray (straight to the palm or the back): rays that travel much
    # farther have left the finger's own cross-section (a web between fingers, a gap).
    central = hits[count // 2]
    reference = central[1] if central is not None else statistics.median(distances)
    limit = ESCAPE_FACTOR * reference
    good = [h is not None and h[1] <= limit for h in hits]
    # Keep the longest run of consecutive good rays (the one nearer the middle on a tie): a
    # skipped ray inside the arc would otherwise leave a long chord across the gap.
    runs, start = [], None
    for i, ok in enumerate(good + [False]):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            runs.append((start, i))
            start = None
    if not runs:
        return [], count
    middle = (count - 1) / 2.0
    first, end = max(runs, key=lambda r: (r[1] - r[0], -abs((r[0] + r[1] - 1) / 2.0 - middle)))
    points = [hits[i][0] for i in range(first, end)]
    # Drop end points reached by a grazing ray (the surface turning away into a web between
    # fingers): their segment is much longer than the arc's typical one.
    while len(points) > 3:
        lengths = [(a - b).length for a, b in zip(points, points[1:])]
        typical = statistics.median(lengths)
        if lengths[0] > JUMP_FACTOR * typical:
            points.pop(0)
        elif lengths[-1] > JUMP_FACTOR * typical:
            points.pop()
        else:
            break
    return points, count - len(points)


def ray_exit(bvh, origin, direction):
    """(location, distance) where a ray from inside the mesh leaves it, or None: a miss, or a
    first hit on a face that looks at the ray (the origin is outside the mesh there)."""
    location, normal, _, distance = bvh.ray_cast(origin, direction, MAX_RAY_M)
    if location is None or normal.dot(direction) <= 0.0:
        return None
    return location, distance


def finger_radius(bvh, frame, offset):
    """Median distance from the bone axis to the surface, `offset` metres along the bone from
    the joint, over 16 rays around it; None when fewer than half of them hit."""
    centre = frame.origin + frame.bone * offset
    distances = []
    for i in range(16):
        angle = 2.0 * math.pi * i / 16
        direction = (frame.y * math.cos(angle) + frame.x * math.sin(angle)).normalized()
        hit = ray_exit(bvh, centre, direction)
        if hit is not None:
            distances.append(hit[1])
    return statistics.median(distances) if len(distances) >= 8 else None


def parameters(side, k):
    """Per-curve width/height/R_min for a finger of scale k (see the header)."""
    out = {}
    for key, (base, lo, hi, step) in PARAMETERS[side].items():
        out[key] = round(round(clamp(base * k, lo, hi) / step) * step, 6)
    return out


# --------------------------------------------------------------------------------------------
# Which creases go where.
# --------------------------------------------------------------------------------------------

def crease_plan(joints):
    """[(finger, label, joint, [(side, [offsets in metres])])] for the joints the rig has."""
    def length(a, b):
        return (joints[a][0].to_translation() - joints[b][0].to_translation()).length

    def spaced(n, spacing):
        return [(i - (n - 1) / 2.0) * spacing for i in range(n)]

    plan = []
    for finger in FINGERS:
        mcp = f"{finger}-finger-phalanx-proximal"
        pip = f"{finger}-finger-phalanx-intermediate"
        dip = f"{finger}-finger-phalanx-distal"
        tip = f"{finger}-finger-tip"
        if not all(n in joints for n in (mcp, pip, dip, tip)):
            continue
        l_prox, l_mid = length(mcp, pip), length(pip, dip)
        pip_palmar = clamp(0.1 * l_mid, 0.002, 0.003)
        pip_dorsal = clamp(0.07 * l_mid, 0.0015, 0.002)
        plan.append((finger, "mcp", mcp, [("palmar", [0.25 * l_prox])]))
        plan.append((finger, "pip", pip, [("palmar", spaced(2, pip_palmar)),
                                          ("dorsal", spaced(3, pip_dorsal))]))
        plan.append((finger, "dip", dip, [("palmar", [-0.04 * l_mid]),
                                          ("dorsal", spaced(2, pip_dorsal))]))
    mcp, ip, tip = "thumb-phalanx-proximal", "thumb-phalanx-distal", "thumb-tip"
    if all(n in joints for n in (mcp, ip, tip)):
        l_prox = length(mcp, ip)
        ip_dorsal = clamp(0.07 * l_prox, 0.0015, 0.002)
        plan.append(("thumb", "mcp", mcp, [("palmar", [0.1 * l_prox])]))
        plan.append(("thumb", "ip", ip, [("palmar", [0.0]),
                                         ("dorsal", spaced(2, ip_dorsal))]))
    return plan


def make_curve_object(name, points, collection, props):
    """A poly-spline curve object through `points` (Blender space) with custom properties."""
    data = bpy.data.curves.new(name, "CURVE")
    data.dimensions = "3D"
    data.bevel_depth = 0.0003  # visible when the saved scene is opened; the exporter ignores it
    spline = data.splines.new("POLY")
    spline.points.add(len(points) - 1)
    for point, co in zip(spline.points, points):
        point.co = (co.x, co.y, co.z, 1.0)
    obj = bpy.data.objects.new(name, data)
    for key, value in props.items():
        obj[key] = value
    collection.objects.link(obj)
    return obj


def place(mesh_path, joints_path, rig, out_path, blend_out=None):
    for obj in list(bpy.data.objects):  # an empty scene (no startup cube, camera, light)
        bpy.data.objects.remove(obj, do_unlink=True)
    verts_rig, faces = load_obj(mesh_path)
    joints, axes = load_joints(joints_path)
    mesh_obj = make_mesh_object(verts_rig, faces)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    bvh = BVHTree.FromObject(mesh_obj, depsgraph)

    collection = bpy.data.collections.new(COLLECTION)
    bpy.context.scene.collection.children.link(collection)
    scene = bpy.context.scene
    scene["rig"] = rig
    for key, value in parameters("palmar", 1.0).items():
        scene[key] = value
    scene["side"] = "palmar"

    plan = crease_plan(joints)
    if not plan:
        raise SystemExit(f"place_wrinkle_curves: error: {joints_path}: no finger joints "
                         "with WebXR roles or names (index-finger-phalanx-proximal, ...)")
    made = []
    for finger, label, joint, sides in plan:
        frame = Frame(joints[joint], axes)
        for side, offsets in sides:
            # The finger's size where this group of curves sits (not at the joint: the MCP
            # lies inside the palm).
            group_offset = statistics.mean(offsets)
            radius = finger_radius(bvh, frame, group_offset)
            if radius is None:
                print(f"warning: {joint}: the bone axis is not inside the mesh at "
                      f"{group_offset * 1e3:+.1f} mm; {side} curves skipped")
                continue
            k = clamp(radius / REFERENCE_RADIUS_M, *SCALE_RANGE)
            half_angle, count, _ = ARCS[side]
            props = {"side": side, "joint": joints[joint][2], **parameters(side, k)}
            for index, offset in enumerate(offsets):
                name = f"{finger}-{label}-{side}-{index}"
                points, skipped = cast_arc(bvh, frame, offset, side, half_angle, count)
                if len(points) < 3:
                    print(f"warning: {name}: only {len(points)} ray hit(s); curve skipped")
                    continue
                make_curve_object(name, points, collection, props)
                made.append((name, len(points), skipped, radius, offset, props))

    doc = exporter.export_wrinkle_curves(out_path, collection=COLLECTION, axis="gltf", rig=rig)
    check_on_surface(doc, verts_rig, faces, out_path)
    for name, n, skipped, radius, offset, props in made:
        print(f"  {name:24s} {n:2d} points{f' ({skipped} skipped)' if skipped else '':14s} "
              f"r={radius * 1e3:4.1f} mm offset={offset * 1e3:+5.2f} mm "
              f"width={props['width_m'] * 1e3:.1f} height={props['max_height_m'] * 1e3:.2f} "
              f"r_min={props['r_min_m'] * 1e3:.2f} mm")
    print(f"place_wrinkle_curves: wrote {len(doc['curves'])} curves for rig {rig!r} "
          f"to {out_path}")
    if blend_out:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(blend_out))
    return doc


def check_on_surface(doc, verts_rig, faces, out_path, tolerance=1e-6):
    """Every exported point must lie on the rig-space mesh (proves the axis round trip), and
    every segment's midpoint near it: the loader's binding refuses a curve that strays more
    than 2 x width_m off the surface; this keeps a margin (1 x width_m)."""
    bvh = BVHTree.FromPolygons([Vector(v) for v in verts_rig], faces)
    defaults = doc["defaults"]
    worst_point, worst_chord = 0.0, 0.0
    for curve in doc["curves"]:
        points = [Vector(p) for p in curve["points"]]
        for p in points:
            worst_point = max(worst_point, bvh.find_nearest(p)[3])
        width = curve.get("width_m", defaults["width_m"])
        for a, b in zip(points, points[1:]):
            chord = bvh.find_nearest((a + b) / 2.0)[3]
            if chord > width:
                raise SystemExit(f"place_wrinkle_curves: error: {curve['name']}: a segment "
                                 f"passes {chord * 1e3:.2f} mm off the surface")
            worst_chord = max(worst_chord, chord)
    if worst_point > tolerance:
        raise SystemExit(f"place_wrinkle_curves: error: {out_path}: a point lies "
                         f"{worst_point * 1e6:.2f} um off the rig-space mesh (axis round trip "
                         "broken)")
    print(f"place_wrinkle_curves: all points on the rig-space mesh (worst "
          f"{worst_point * 1e9:.1f} nm), segment midpoints within {worst_chord * 1e3:.3f} mm")


def main(argv):
    parser = argparse.ArgumentParser(
        prog="blender -b --factory-startup --python place_wrinkle_curves.py --",
        description="Place crease curves from a rig's skeleton and export them.")
    parser.add_argument("--mesh", required=True, help="bind-pose mesh OBJ (rig space)")
    parser.add_argument("--joints", required=True, help="joints JSON (handcast-deform "
                                                        "--joints-out)")
    parser.add_argument("--rig", required=True, help="rig name written to the file")
    parser.add_argument("--out", required=True, help="output wrinkle-curve JSON")
    parser.add_argument("--blend-out", help="also save the scene as this .blend")
    args = parser.parse_args(argv)
    try:
        place(args.mesh, args.joints, args.rig, args.out, args.blend_out)
    except (OSError, ValueError, KeyError, exporter.ExportError) as e:
        print(f"place_wrinkle_curves: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    status = main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
    sys.stdout.flush()
    sys.exit(status)
