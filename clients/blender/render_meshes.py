# SPDX-License-Identifier: MIT
"""Render handcast meshes (PLY or OBJ) to a PNG, headless, with Cycles on the CPU.

    blender -b --factory-startup --python clients/blender/render_meshes.py -- \\
        --out pic.png [--color skin|compression] [--view palm|side|back] \\
        [--layout side-by-side|overlay] [--labels "DQS,wrinkled"] [--joints joints.json] \\
        [--curves configs/wrinkles/finger.json] [--samples 48] [--size 800x600] \\
        mesh1.ply [mesh2.ply ...]

Inputs are what handcast-deform (and the wrinkle tools) write: meshes in rig space (metres,
glTF's Y up). They are brought into Blender's Z-up space with the glTF importer's mapping,
(x, y, z) -> (x, -z, y), so a render matches what an artist sees after importing the asset.

* Meshes: binary or ASCII PLY (vertex x, y, z; optional nx, ny, nz; optional float
  ``compression``; faces as a list property) or Wavefront OBJ (v, vn, f). Normals from the file
  are used as custom split normals, so the glTF hand's UV/normal seams do not show.
* ``--color skin`` (default): one neutral skin-like material. ``--color compression``: vertex
  colours from the PLY's ``compression`` property, 0 (none) blue through cyan, green and
  yellow to red at ``--compression-max`` (default 0.3) and above, as the seed's Figure 3
  colours its stretch map (red compressed, blue none). Meshes without the property are grey.
* ``--view``: the camera looks at the palm, the side (along the hand's local X) or the back,
  with the fingers pointing up. The hand's frame is the root joint's bind frame from
  ``--joints`` (handcast-deform --joints-out) when given, else the WebXR/builtin-finger
  convention (fingers along -Z, palm toward -Y). The orthographic camera frames every input,
  so renders of the same inputs from the same view are directly comparable.
* ``--layout side-by-side`` (default for several meshes) sets them next to each other with a
  label under each (file names, or ``--labels``); ``overlay`` leaves them where they are.
* ``--curves FILE`` draws a wrinkle-curve file's curves (rest space) on every mesh as thin
  tubes: palmar orange, dorsal green. Only meaningful on rest-pose meshes.

Lighting is a soft studio setup (large key and fill area lights, a rim light and a dim grey
world); no denoiser is used when Blender was built without one (Debian's is), so the sample
count is kept moderate and the lights large to keep noise low. Typical time: 20-40 s on 2 cores.
"""

import argparse
import json
import math
import os
import struct
import sys

import bpy
import numpy
from mathutils import Matrix, Vector

#: rig (glTF, Y-up) -> Blender (Z-up): (x, y, z) -> (x, -z, y).
RIG_TO_BLENDER = Matrix(((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)))

SKIN_SRGB = (0.80, 0.60, 0.50)
#: Compression colour ramp (sRGB): none -> full, as in a stretch-tensor map.
RAMP_SRGB = ((0.00, (0.10, 0.20, 0.90)), (0.25, (0.10, 0.75, 0.95)),
             (0.50, (0.20, 0.85, 0.30)), (0.75, (0.98, 0.85, 0.15)),
             (1.00, (0.90, 0.10, 0.08)))
CURVE_SRGB = {"palmar": (1.0, 0.45, 0.05), "dorsal": (0.10, 0.75, 0.25)}


def srgb_to_linear(c):
    return tuple(x / 12.92 if x <= 0.04045 else ((x + 0.055) / 1.055) ** 2.4 for x in c)


# --------------------------------------------------------------------------------------------
# Reading meshes.
# --------------------------------------------------------------------------------------------

class MeshData:
    """Positions (rig space), faces, optional per-vertex normals and per-vertex compression."""

    def __init__(self, name):
        self.name = name
        self.positions = []      # [(x, y, z)]
        self.faces = []          # [[i, j, k, ...]]
        self.normals = None      # per vertex [(x, y, z)] or None
        self.loop_normals = None # per face corner (OBJ vn) or None
        self.compression = None  # per vertex [float] or None


PLY_TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
             "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I",
             "uint32": "I", "float": "f", "float32": "f", "double": "d", "float64": "d"}


def read_ply(path):
    """A PLY file (ascii, binary_little_endian or binary_big_endian)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    body = data.index(b"\n", end) + 1
    fmt, elements = None, []  # elements: [name, count, [(prop, type, list count type)]]
    for line in data[:end].decode("ascii", "replace").splitlines()[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append([parts[1], int(parts[2]), []])
        elif parts[0] == "property":
            if parts[1] == "list":
                elements[-1][2].append((parts[4], PLY_TYPES[parts[3]], PLY_TYPES[parts[2]]))
            else:
                elements[-1][2].append((parts[2], PLY_TYPES[parts[1]], None))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"{path}: unsupported PLY format {fmt!r}")

    mesh = MeshData(os.path.splitext(os.path.basename(path))[0])
    tables = {}
    if fmt == "ascii":
        tokens = data[body:].split()
        pos = 0
        for name, count, props in elements:
            rows = []
            for _ in range(count):
                row = {}
                for prop, _, list_type in props:
                    if list_type:
                        n = int(tokens[pos])
                        row[prop] = [int(t) for t in tokens[pos + 1:pos + 1 + n]]
                        pos += 1 + n
                    else:
                        row[prop] = float(tokens[pos])
                        pos += 1
                rows.append(row)
            tables[name] = rows
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        pos = body
        for name, count, props in elements:
            if all(lt is None for _, _, lt in props):
                # Fixed-size rows: read them all at once.
                dtype = numpy.dtype([(p, order + t) for p, t, _ in props])
                array = numpy.frombuffer(data, dtype=dtype, count=count, offset=pos)
                pos += dtype.itemsize * count
                tables[name] = {p: array[p].astype(float) for p, _, _ in props}
            else:
                rows = []
                for _ in range(count):
                    row = {}
                    for prop, t, list_type in props:
                        if list_type:
                            (n,) = struct.unpack_from(order + list_type, data, pos)
                            pos += struct.calcsize(list_type)
                            row[prop] = list(struct.unpack_from(f"{order}{n}{t}", data, pos))
                            pos += struct.calcsize(t) * n
                        else:
                            (row[prop],) = struct.unpack_from(order + t, data, pos)
                            pos += struct.calcsize(t)
                    rows.append(row)
                tables[name] = rows

    def column(table, prop):
        if isinstance(table, dict):
            return list(table[prop]) if prop in table else None
        return [r[prop] for r in table] if table and prop in table[0] else None

    vertex = tables.get("vertex")
    xs, ys, zs = (column(vertex, p) for p in ("x", "y", "z"))
    if xs is None or ys is None or zs is None:
        raise ValueError(f"{path}: no vertex x, y, z")
    mesh.positions = list(zip(xs, ys, zs))
    nx, ny, nz = (column(vertex, p) for p in ("nx", "ny", "nz"))
    if nx is not None and ny is not None and nz is not None:
        mesh.normals = list(zip(nx, ny, nz))
    mesh.compression = column(vertex, "compression")
    faces = tables.get("face", [])
    for row in faces:
        indices = row.get("vertex_indices", row.get("vertex_index"))
        if indices and len(indices) >= 3:
            mesh.faces.append(list(indices))
    return mesh


def read_obj(path):
    """A Wavefront OBJ: v, vn and f (v, v/vt, v//vn, v/vt/vn; negative indices allowed)."""
    mesh = MeshData(os.path.splitext(os.path.basename(path))[0])
    normals, loop_normals = [], []
    with open(path, encoding="utf-8") as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                mesh.positions.append(tuple(float(c) for c in parts[1:4]))
            elif parts[0] == "vn":
                normals.append(tuple(float(c) for c in parts[1:4]))
            elif parts[0] == "f":
                face, corner_normals = [], []
                for token in parts[1:]:
                    fields = token.split("/")
                    i = int(fields[0])
                    face.append(i - 1 if i > 0 else len(mesh.positions) + i)
                    if len(fields) == 3 and fields[2]:
                        j = int(fields[2])
                        corner_normals.append(j - 1 if j > 0 else len(normals) + j)
                mesh.faces.append(face)
                loop_normals.append(corner_normals if len(corner_normals) == len(face) else None)
    if normals and all(ln is not None for ln in loop_normals):
        mesh.loop_normals = [normals[j] for ln in loop_normals for j in ln]
    return mesh


def read_mesh(path):
    ext = os.path.splitext(path)[1].lower()
    if ext == ".ply":
        return read_ply(path)
    if ext == ".obj":
        return read_obj(path)
    raise ValueError(f"{path}: expected a .ply or .obj file")


# --------------------------------------------------------------------------------------------
# Scene.
# --------------------------------------------------------------------------------------------

def ramp(t):
    """The compression colour (linear RGB) for t in [0, 1]."""
    t = max(0.0, min(1.0, t))
    for (t0, c0), (t1, c1) in zip(RAMP_SRGB, RAMP_SRGB[1:]):
        if t <= t1:
            u = (t - t0) / (t1 - t0)
            return srgb_to_linear(tuple(a + (b - a) * u for a, b in zip(c0, c1)))
    return srgb_to_linear(RAMP_SRGB[-1][1])


def make_material(name, color_attribute=None):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*srgb_to_linear(SKIN_SRGB), 1.0)
    bsdf.inputs["Roughness"].default_value = 0.55
    bsdf.inputs["Specular"].default_value = 0.35
    bsdf.inputs["Sheen"].default_value = 0.3  # a soft skin-like edge
    if color_attribute:
        node = mat.node_tree.nodes.new("ShaderNodeVertexColor")
        node.layer_name = color_attribute
        mat.node_tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
        bsdf.inputs["Sheen"].default_value = 0.0
        bsdf.inputs["Specular"].default_value = 0.2
    return mat


def make_flat_material(name, srgb, emission=0.0):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*srgb_to_linear(srgb), 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular"].default_value = 0.0
    if emission:
        bsdf.inputs["Emission"].default_value = (*srgb_to_linear(srgb), 1.0)
        bsdf.inputs["Emission Strength"].default_value = emission
    return mat


def add_mesh_object(data, color, compression_max, skin_material):
    """A Blender object for `data` (rig space -> Blender space)."""
    verts = [tuple(RIG_TO_BLENDER @ Vector(p)) for p in data.positions]
    mesh = bpy.data.meshes.new(data.name)
    mesh.from_pydata(verts, [], data.faces)
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    if data.normals is not None or data.loop_normals is not None:
        mesh.use_auto_smooth = True
        mesh.auto_smooth_angle = math.pi
        if data.normals is not None:
            mesh.normals_split_custom_set_from_vertices(
                [tuple((RIG_TO_BLENDER @ Vector(n)).normalized()) for n in data.normals])
        else:
            mesh.normals_split_custom_set(
                [tuple((RIG_TO_BLENDER @ Vector(n)).normalized()) for n in data.loop_normals])
    mesh.validate(clean_customdata=False)
    obj = bpy.data.objects.new(data.name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    if color == "compression":
        layer = mesh.color_attributes.new("compression", "FLOAT_COLOR", "POINT")
        if data.compression is not None:
            colors = [ramp(c / compression_max) for c in data.compression]
        else:
            print(f"warning: {data.name}: no 'compression' property; drawn grey")
            colors = [srgb_to_linear((0.6, 0.6, 0.6))] * len(verts)
        layer.data.foreach_set("color", [v for c in colors for v in (*c, 1.0)])
        obj.data.materials.append(make_material(f"{data.name}-compression", "compression"))
    else:
        obj.data.materials.append(skin_material)
    return obj


def add_curves(path, offset, materials):
    """A wrinkle-curve file's curves as thin tubes (rest space), moved by `offset`."""
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    default_side = doc.get("defaults", {}).get("side", "palmar")
    for i, curve in enumerate(doc["curves"]):
        side = curve.get("side", default_side)
        data = bpy.data.curves.new(curve.get("name", f"curve-{i}"), "CURVE")
        data.dimensions = "3D"
        data.bevel_depth = 0.00035
        data.bevel_resolution = 2
        spline = data.splines.new("POLY")
        spline.points.add(len(curve["points"]) - 1)
        for point, p in zip(spline.points, curve["points"]):
            point.co = (*(RIG_TO_BLENDER @ Vector(p)), 1.0)
        spline.use_cyclic_u = bool(curve.get("closed", False))
        obj = bpy.data.objects.new(data.name, data)
        obj.location = offset
        data.materials.append(materials[side])
        bpy.context.scene.collection.objects.link(obj)


def hand_frame(joints_path):
    """(palm direction, finger direction, across) in Blender space."""
    palm, finger, across = Vector((0, -1, 0)), Vector((0, 0, -1)), Vector((1, 0, 0))
    if joints_path:
        with open(joints_path, encoding="utf-8") as f:
            joints = json.load(f)["joints"]
        root = next(j for j in joints if j.get("parent", -1) < 0)
        m = root["bind_world"]  # column-major 4x4
        across = Vector(m[0:3])
        palm = -Vector(m[4:7])
        finger = -Vector(m[8:11])
    return tuple((RIG_TO_BLENDER @ v).normalized() for v in (palm, finger, across))


def view_basis(view, joints_path):
    """Camera (forward, up, right) in Blender space for a view name."""
    palm, finger, across = hand_frame(joints_path)
    forward = {"palm": -palm, "back": palm, "side": -across}[view]
    up = (finger - forward * finger.dot(forward)).normalized()
    right = forward.cross(up).normalized()
    return forward, up, right


def extents(obj, right, up, forward):
    """(min, max) of the object's world vertices along right, up and forward."""
    coords = numpy.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", coords)
    coords = coords.reshape(-1, 3) + numpy.array(obj.location)
    axes = numpy.array([right, up, forward]).T
    projected = coords @ axes
    return projected.min(axis=0), projected.max(axis=0)


def setup_world_and_lights(centre, forward, up, right, size):
    scene = bpy.context.scene
    world = bpy.data.worlds.new("studio")
    world.use_nodes = True
    background = world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = (*srgb_to_linear((0.82, 0.83, 0.86)), 1.0)
    background.inputs["Strength"].default_value = 0.25
    scene.world = world

    def area_light(name, direction, power, scale):
        light = bpy.data.lights.new(name, "AREA")
        light.shape = "DISK"
        light.size = size * scale
        light.energy = power * size * size  # keep the exposure independent of scene size
        obj = bpy.data.objects.new(name, light)
        obj.location = centre + direction.normalized() * size * 2.5
        # Area lights shine along their local -Z.
        obj.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
        scene.collection.objects.link(obj)

    # Key from the upper left of the camera, fill from the right, rim from behind.
    area_light("key", -forward * 1.0 + up * 0.8 - right * 0.7, 380.0, 1.6)
    area_light("fill", -forward * 1.0 - up * 0.2 + right * 1.0, 90.0, 2.0)
    area_light("rim", forward * 1.0 + up * 0.9 + right * 0.3, 350.0, 1.2)


def setup_camera(centre, forward, up, right, width, height, aspect):
    scene = bpy.context.scene
    cam_data = bpy.data.cameras.new("camera")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = max(width, height * aspect) * 1.12
    cam_data.clip_start = 0.001
    cam_data.clip_end = 100.0
    cam = bpy.data.objects.new("camera", cam_data)
    cam.matrix_world = Matrix.Translation(centre - forward * 5.0) @ Matrix(
        (right, up, -forward)).transposed().to_4x4()
    scene.collection.objects.link(cam)
    scene.camera = cam


def add_label(text, location, forward, up, right, size, material):
    curve = bpy.data.curves.new(f"label-{text}", "FONT")
    curve.body = text
    curve.size = size
    curve.align_x = "CENTER"
    curve.align_y = "TOP"
    obj = bpy.data.objects.new(f"label-{text}", curve)
    obj.matrix_world = Matrix.Translation(location) @ Matrix(
        (right, up, -forward)).transposed().to_4x4()
    curve.materials.append(material)
    bpy.context.scene.collection.objects.link(obj)


def render(args):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj, do_unlink=True)
    scene = bpy.context.scene
    width_px, height_px = (int(v) for v in args.size.lower().split("x"))
    aspect = width_px / height_px
    forward, up, right = view_basis(args.view, args.joints)

    skin = make_material("skin")
    objects = [add_mesh_object(read_mesh(p), args.color, args.compression_max, skin)
               for p in args.meshes]
    labels = args.labels.split(",") if args.labels else [o.name for o in objects]
    if len(labels) != len(objects):
        raise ValueError(f"--labels: {len(labels)} labels for {len(objects)} meshes")
    side_by_side = args.layout == "side-by-side" and len(objects) > 1

    # Lay the meshes out along the camera's right vector, each after the previous one.
    spans = [extents(o, right, up, forward) for o in objects]
    widest = max(float(hi[0] - lo[0]) for lo, hi in spans)
    gap = 0.15 * widest
    cursor = 0.0
    for obj, (lo, hi) in zip(objects, spans):
        if side_by_side:
            # Only along `right`: heights stay as they are, so meshes of one rig in different
            # poses keep their common root at the same height.
            shift = cursor + (hi[0] - lo[0]) / 2.0 - (lo[0] + hi[0]) / 2.0
            obj.location = Vector(shift * right)
            cursor += float(hi[0] - lo[0]) + gap
    spans = [extents(o, right, up, forward) for o in objects]
    lo = numpy.min([s[0] for s in spans], axis=0)
    hi = numpy.max([s[1] for s in spans], axis=0)
    size = float(max(hi[0] - lo[0], hi[1] - lo[1]))

    show_labels = side_by_side and not args.no_labels
    label_size = 0.05 * size
    if show_labels:
        text_mat = make_flat_material("label", (0.08, 0.08, 0.1))
        for obj, (olo, ohi), label in zip(objects, spans, labels):
            x = (olo[0] + ohi[0]) / 2.0
            # Under the meshes, in front of them (toward the camera) so nothing hides it.
            location = x * right + (lo[1] - 0.5 * label_size) * up + (lo[2] - size) * forward
            add_label(label, Vector(location), forward, up, right, label_size, text_mat)
        lo[1] -= 2.0 * label_size
    if args.curves:
        mats = {side: make_flat_material(f"curve-{side}", c, emission=0.6)
                for side, c in CURVE_SRGB.items()}
        for obj in objects:
            add_curves(args.curves, obj.location, mats)

    centre_rud = (lo + hi) / 2.0
    centre = Vector(centre_rud[0] * right + centre_rud[1] * up + centre_rud[2] * forward)
    setup_camera(centre, forward, up, right, float(hi[0] - lo[0]), float(hi[1] - lo[1]),
                 aspect)
    setup_world_and_lights(centre, forward, up, right, size)

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = args.samples
    scene.cycles.use_adaptive_sampling = True
    scene.cycles.adaptive_threshold = 0.02
    scene.cycles.max_bounces = 4
    scene.cycles.use_denoising = bool(getattr(__import__("_cycles"), "with_openimagedenoise",
                                              False))
    scene.render.threads_mode = "AUTO"
    scene.render.resolution_x, scene.render.resolution_y = width_px, height_px
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    if args.color == "compression":
        # Standard keeps the colour map's hues; without Filmic's roll-off it needs less light.
        scene.view_settings.view_transform = "Standard"
        scene.view_settings.exposure = -0.8
    else:
        scene.view_settings.view_transform = "Filmic"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.filepath = os.path.abspath(args.out)
    bpy.ops.render.render(write_still=True)
    print(f"render_meshes: wrote {args.out}")


def main(argv):
    parser = argparse.ArgumentParser(
        prog="blender -b --factory-startup --python render_meshes.py --",
        description="Render handcast meshes (rig space) to a PNG with Cycles on the CPU.")
    parser.add_argument("meshes", nargs="+", help=".ply or .obj meshes in rig space")
    parser.add_argument("--out", required=True, help="output .png")
    parser.add_argument("--color", choices=("skin", "compression"), default="skin")
    parser.add_argument("--compression-max", type=float, default=0.3,
                        help="compression drawn fully red (default 0.3)")
    parser.add_argument("--view", choices=("palm", "side", "back"), default="palm")
    parser.add_argument("--layout", choices=("side-by-side", "overlay"), default="side-by-side")
    parser.add_argument("--labels", help="comma-separated labels (default: file names)")
    parser.add_argument("--no-labels", action="store_true")
    parser.add_argument("--joints", help="joints JSON whose root bind frame orients the views")
    parser.add_argument("--curves", help="wrinkle-curve JSON to draw on the meshes")
    parser.add_argument("--samples", type=int, default=48)
    parser.add_argument("--size", default="800x600", help="WIDTHxHEIGHT pixels")
    args = parser.parse_args(argv)
    if args.compression_max <= 0:
        parser.error("--compression-max must be > 0")
    try:
        render(args)
    except (OSError, ValueError, KeyError, StopIteration) as e:
        print(f"render_meshes: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    status = main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
    sys.stdout.flush()
    sys.exit(status)
