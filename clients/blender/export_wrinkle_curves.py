# SPDX-License-Identifier: MIT
"""Export Blender curve objects as a handcast wrinkle-curve file.

The seed report places wrinkle curves in advance: they are designed in Blender and exported
into the simulator (configs/wrinkles/README.md describes the file, format
``handcast-wrinkle-curves`` version 1). This module is that exporter. It works three ways:

* as an add-on: File > Export > "handcast wrinkle curves (.json)";
* headless, as a user runs it::

      blender -b scene.blend --python clients/blender/export_wrinkle_curves.py -- \\
          --out curves.json [--selected] [--collection NAME] [--axis gltf|none] [--rig NAME] \\
          [--width-m W] [--max-height-m H] [--r-min-m R] [--side palmar|dorsal]

  (exit status 0 on success, 1 with a one-line message on stderr otherwise);
* as a Python module: ``export_wrinkle_curves(path, ...)`` (clients/blender/
  place_wrinkle_curves.py and tests/blender/test_exporter.py use it).

What is exported
    Every object of type CURVE in the scope (the whole scene, one collection and its children,
    optionally only the selected objects), in the scope's own order. Each spline becomes one
    polyline: Blender evaluates the curve exactly as it draws it (Bezier and NURBS splines at
    their resolution, poly splines as they are, modifiers included), with the object's world
    transform applied. Bevel, extrusion and 2D fill are ignored, so a curve can be given some
    thickness to be visible while designing. A cyclic spline gives ``"closed": true`` (the
    first point is not repeated).

Per-curve parameters
    Custom properties of the object (or, failing that, of its curve data): ``width_m``,
    ``max_height_m``, ``r_min_m`` (numbers, metres), ``side`` ("palmar"/"dorsal") and
    ``joint`` (a joint name). The curve's ``name`` is the object name (``name.1``, ``name.2``
    ... when the object has several splines). What a curve does not give comes from the file's
    ``defaults``: the command line (or the operator's fields) first, then custom properties of
    the scene with the same names (and ``rig`` for the rig name), then the built-in values
    BUILTIN_DEFAULTS below.

Coordinates
    ``--axis gltf`` (default): the file is in the rig's glTF space (Y up). Blender's glTF
    importer maps glTF (x, y, z) to Blender (x, -z, y); the exporter undoes it, writing
    Blender (X, Y, Z) as (X, Z, -Y). A curve drawn on an imported glTF hand therefore lands on
    the hand's own vertex coordinates. ``--axis none`` writes Blender world coordinates as
    they are. Values are written at float32 precision (Blender's own), in metres: the scene's
    unit scale is not applied, as Blender's glTF exporter does not apply it either.

Validation
    What is written is checked against the same rules as the C++ loader
    (server/wrinkle/wrinkle_curves.cpp): at least 2 points (3 when closed), finite
    coordinates within +-100 m, a polyline of non-zero length, lengths in range
    (0 < width_m <= 0.05, 0 <= max_height_m <= 0.02, 0 <= r_min_m <= 0.05), side palmar or
    dorsal. A failure raises ExportError (the operator reports it, the command line exits 1)
    naming the object, and nothing is written.
"""

import argparse
import json
import math
import os
import sys

import bpy
import numpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

bl_info = {
    "name": "handcast wrinkle curves",
    "author": "handcast",
    "version": (1, 0, 0),
    "blender": (3, 4, 0),
    "location": "File > Export > handcast wrinkle curves (.json)",
    "description": "Export curve objects as handcast wrinkle curves "
                   "(handcast-wrinkle-curves v1, rig space, metres)",
    "category": "Import-Export",
}

FORMAT = "handcast-wrinkle-curves"
VERSION = 1

#: Numeric per-curve parameters (metres): (name, must be > 0, maximum). Same limits as the C++
#: loader (kMaxWrinkleWidthM, kMaxWrinkleHeightM, kMaxWrinkleRMinM).
LENGTH_PARAMS = (
    ("width_m", True, 0.05),
    ("max_height_m", False, 0.02),
    ("r_min_m", False, 0.05),
)
SIDES = ("palmar", "dorsal")
MAX_CURVES = 1024
MAX_POINTS = 4096
MAX_COORDINATE_M = 100.0

#: Used when neither the command line nor the scene gives a default: a crease on an adult
#: finger (see place_wrinkle_curves.py for how these were chosen).
BUILTIN_DEFAULTS = {"width_m": 0.0035, "max_height_m": 0.001, "r_min_m": 0.0005,
                    "side": "palmar"}

AXES = ("gltf", "none")


class ExportError(Exception):
    """Raised when the curves cannot be exported; the message names the object."""


# --------------------------------------------------------------------------------------------
# Values and validation (no bpy needed below this line until "Gathering curves").
# --------------------------------------------------------------------------------------------

def _f32(value):
    """`value` rounded to float32 and returned as the shortest Python float that reads back to
    the same float32 (so 0.0734 is written as 0.0734, not 0.07339999824762344). -0.0 -> 0.0."""
    return float(str(numpy.float32(value))) + 0.0


def blender_to_rig(co, axis="gltf"):
    """A Blender world-space point -> rig-space [x, y, z] (see "Coordinates" above)."""
    x, y, z = float(co[0]), float(co[1]), float(co[2])
    if axis == "gltf":
        return [_f32(x), _f32(z), _f32(-y)]
    if axis == "none":
        return [_f32(x), _f32(y), _f32(z)]
    raise ExportError(f"axis: expected one of {', '.join(AXES)}, got {axis!r}")


def rig_to_blender(p):
    """Inverse of blender_to_rig(axis="gltf"): the glTF importer's (x, y, z) -> (x, -z, y)."""
    return (p[0], -p[2], p[1])


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_length(name, value, where):
    """Checks one of LENGTH_PARAMS and returns it as a float; raises ExportError."""
    for key, positive, maximum in LENGTH_PARAMS:
        if key != name:
            continue
        # Checked as the loader will see it: rounded to float32 (1e-50 becomes 0).
        v = _f32(value) if _is_number(value) and math.isfinite(value) else math.nan
        ok = math.isfinite(v) and (v > 0.0 if positive else v >= 0.0) and v <= maximum
        if not ok:
            lo = "(0" if positive else "[0"
            raise ExportError(f"{where}{name} = {value!r}: expected a finite number in "
                              f"{lo}, {maximum:g}] metres")
        return v
    raise ExportError(f"{where}{name}: not a wrinkle parameter")


def check_side(value, where):
    if value not in SIDES:
        raise ExportError(f"{where}side = {value!r}: expected \"palmar\" or \"dorsal\"")
    return value


def validate_curve(curve, defaults, where):
    """Checks one curve entry (a dict as written to the file) with the file's defaults.

    `where` prefixes every message, e.g. "object 'index-pip-palmar-0': ".
    """
    known = {"name", "side", "joint", "points", "closed", "comment"} | {
        k for k, _, _ in LENGTH_PARAMS}
    for key in curve:
        if key not in known:
            raise ExportError(f"{where}{key}: unknown field")
    for key in ("name", "joint"):
        if key in curve and not isinstance(curve[key], str):
            raise ExportError(f"{where}{key} = {curve[key]!r}: expected a string")
    if "side" in curve:
        check_side(curve["side"], where)
    elif "side" not in defaults:
        raise ExportError(f"{where}side: missing (and no defaults.side)")
    closed = curve.get("closed", False)
    if not isinstance(closed, bool):
        raise ExportError(f"{where}closed = {closed!r}: expected true or false")
    points = curve.get("points")
    if not isinstance(points, list):
        raise ExportError(f"{where}points: expected a list of [x, y, z]")
    needed = 3 if closed else 2
    if len(points) < needed:
        kind = "a closed" if closed else "an open"
        raise ExportError(f"{where}points: {len(points)} point(s); {kind} curve needs at "
                          f"least {needed}")
    if len(points) > MAX_POINTS:
        raise ExportError(f"{where}points: {len(points)} points, more than {MAX_POINTS} "
                          "(lower the curve's resolution)")
    for i, p in enumerate(points):
        if not (isinstance(p, (list, tuple)) and len(p) == 3 and all(
                _is_number(c) and math.isfinite(c) and abs(c) <= MAX_COORDINATE_M for c in p)):
            raise ExportError(f"{where}points[{i}] = {p!r}: expected [x, y, z] finite numbers "
                              f"(metres, within +-{MAX_COORDINATE_M:g})")
    length = sum(math.dist(points[i - 1], points[i]) for i in range(1, len(points)))
    if not length > 0.0:
        raise ExportError(f"{where}points: the polyline has zero length (all points coincide)")
    for key, _, _ in LENGTH_PARAMS:
        if key in curve:
            check_length(key, curve[key], where)
        elif key not in defaults:
            raise ExportError(f"{where}{key}: missing (and no defaults.{key})")


def validate_document(doc):
    """Checks a whole document (dict) against the format; raises ExportError."""
    if not isinstance(doc, dict):
        raise ExportError("expected a JSON object")
    for key in doc:
        if key not in ("format", "version", "rig", "units", "defaults", "curves", "comment"):
            raise ExportError(f"{key}: unknown field")
    if doc.get("format") != FORMAT:
        raise ExportError(f"format: expected {FORMAT!r}")
    if doc.get("version") != VERSION or isinstance(doc.get("version"), bool):
        raise ExportError(f"version: expected the integer {VERSION}")
    if doc.get("units") != "m":
        raise ExportError("units: expected \"m\"")
    if "rig" in doc and not isinstance(doc["rig"], str):
        raise ExportError("rig: expected a string")
    defaults = doc.get("defaults", {})
    if not isinstance(defaults, dict):
        raise ExportError("defaults: expected an object")
    for key, value in defaults.items():
        if key == "side":
            check_side(value, "defaults.")
        else:
            check_length(key, value, "defaults.")
    curves = doc.get("curves")
    if not isinstance(curves, list):
        raise ExportError("curves: expected a list")
    if len(curves) > MAX_CURVES:
        raise ExportError(f"curves: {len(curves)} curves, more than {MAX_CURVES}")
    for i, curve in enumerate(curves):
        if not isinstance(curve, dict):
            raise ExportError(f"curves[{i}]: expected an object")
        validate_curve(curve, defaults, f"curves[{i}] ({curve.get('name', '?')}): ")


def format_document(doc):
    """JSON text: one line per field and one line per point, so diffs stay readable."""
    def dump(v):
        return json.dumps(v, allow_nan=False)

    lines = ["{"]
    head = [f'  "{k}": {dump(doc[k])}' for k in ("format", "version", "rig", "units", "defaults")
            if k in doc]
    lines.append(",\n".join(head) + ",")
    lines.append('  "curves": [')
    blocks = []
    for curve in doc["curves"]:
        fields = []
        for key, value in curve.items():
            if key == "points":
                pts = ",\n".join(f"        {dump(p)}" for p in value)
                fields.append(f'      "points": [\n{pts}\n      ]')
            else:
                fields.append(f'      "{key}": {dump(value)}')
        blocks.append("    {\n" + ",\n".join(fields) + "\n    }")
    lines.append(",\n".join(blocks))
    lines.append("  ]")
    lines.append("}")
    text = "\n".join(lines) + "\n"
    if json.loads(text) != doc:  # the hand-made layout must say exactly what doc says
        raise ExportError("internal error: formatted JSON differs from the document")
    return text


# --------------------------------------------------------------------------------------------
# Gathering curves from Blender.
# --------------------------------------------------------------------------------------------

def _scope_objects(scene, view_layer, selected_only, collection):
    """Curve objects in scope, in the scope's order, without duplicates."""
    if collection:
        coll = bpy.data.collections.get(collection)
        if coll is None:
            names = ", ".join(sorted(c.name for c in bpy.data.collections)) or "none"
            raise ExportError(f"no collection named {collection!r} (collections: {names})")
        candidates = coll.all_objects
    else:
        candidates = scene.collection.all_objects
    seen, objects = set(), []
    for obj in candidates:
        if obj.type != "CURVE" or obj.name in seen:
            continue
        if selected_only and not obj.select_get(view_layer=view_layer):
            continue
        seen.add(obj.name)
        objects.append(obj)
    return objects


def _chains(mesh, where):
    """Splits an edge-only mesh (an evaluated, unbevelled curve) into ordered polylines.

    Returns [(vertex indices, closed)], in order of their first vertex: Blender writes each
    spline's points consecutively, in spline order.
    """
    n = len(mesh.vertices)
    if len(mesh.polygons):
        raise ExportError(f"{where}evaluates to a surface, not lines (a modifier that makes "
                          "faces?)")
    neighbours = [set() for _ in range(n)]
    for edge in mesh.edges:
        a, b = edge.vertices
        if a != b:
            neighbours[a].add(b)
            neighbours[b].add(a)
    for i, nbrs in enumerate(neighbours):
        if len(nbrs) > 2:
            raise ExportError(f"{where}evaluates to branching lines at point {i} "
                              "(a modifier that merges splines?)")
    neighbours = [sorted(nbrs) for nbrs in neighbours]
    visited = [False] * n
    chains = []
    for start in range(n):
        if visited[start]:
            continue
        # The connected component of `start`: a simple path or a simple cycle.
        component, stack = [], [start]
        visited[start] = True
        while stack:
            v = stack.pop()
            component.append(v)
            for w in neighbours[v]:
                if not visited[w]:
                    visited[w] = True
                    stack.append(w)
        # Walk it from its lower end (a path) or from its lowest vertex towards the lower of
        # its two neighbours (a cycle), which follows the spline's own order.
        ends = sorted(v for v in component if len(neighbours[v]) < 2)
        first = ends[0] if ends else min(component)
        order, prev, cur = [first], None, first
        while True:
            candidates = [w for w in neighbours[cur] if w != prev]
            if not candidates or candidates[0] == first:
                break
            prev, cur = cur, candidates[0]
            order.append(cur)
        chains.append((order, not ends))
    return chains


def _object_param(obj, key):
    """A custom property of the object, else of its curve data, else None."""
    if key in obj.keys():
        return obj[key]
    if obj.data is not None and key in obj.data.keys():
        return obj.data[key]
    return None


def _plain(value):
    """IDProperty values -> plain Python (numbers stay numbers, strings stay strings)."""
    if isinstance(value, (bool, int, float, str)):
        return value
    try:
        return value.to_dict() if hasattr(value, "to_dict") else list(value)
    except TypeError:
        return str(value)


def _evaluate_polylines(context, objects):
    """{object name: [(world points, closed)]} using Blender's own curve evaluation.

    Each object is evaluated through a temporary copy with bevel, extrusion and fill removed
    (so the result is lines, whatever the designer used to make the curve visible), linked to
    the scene only while it is evaluated. The originals are not touched.
    """
    scene = context.scene
    temps = []
    try:
        for obj in objects:
            data = obj.data.copy()
            data.bevel_depth = 0.0
            data.extrude = 0.0
            data.bevel_object = None
            data.taper_object = None
            if data.dimensions == "2D":
                data.fill_mode = "NONE"
            temp = obj.copy()
            temp.data = data
            temp.hide_viewport = False
            scene.collection.objects.link(temp)
            temps.append((obj, temp, data))
        depsgraph = context.evaluated_depsgraph_get()
        result = {}
        for obj, temp, _ in temps:
            where = f"object {obj.name!r}: "
            evaluated = temp.evaluated_get(depsgraph)
            mesh = evaluated.to_mesh()
            try:
                matrix = evaluated.matrix_world.copy()
                if mesh is None:
                    raise ExportError(f"{where}evaluates to nothing")
                result[obj.name] = [
                    ([matrix @ mesh.vertices[i].co for i in order], closed)
                    for order, closed in _chains(mesh, where)]
            finally:
                evaluated.to_mesh_clear()
        return result
    finally:
        for _, temp, data in temps:
            bpy.data.objects.remove(temp, do_unlink=True)
            bpy.data.curves.remove(data, do_unlink=True)


def resolve_defaults(scene, overrides=None):
    """The file's defaults: `overrides` (values that are not None), then scene custom
    properties of the same names, then BUILTIN_DEFAULTS. Raises ExportError on bad values."""
    defaults = {}
    overrides = overrides or {}
    for key in ("width_m", "max_height_m", "r_min_m", "side"):
        if overrides.get(key) is not None:
            value, source = overrides[key], "default "
        elif scene is not None and key in scene.keys():
            value, source = _plain(scene[key]), f"scene {scene.name!r} custom property "
        else:
            value, source = BUILTIN_DEFAULTS[key], "built-in default "
        defaults[key] = check_side(value, source) if key == "side" else check_length(
            key, value, source)
    return defaults


def build_document(context=None, selected_only=False, collection=None, axis="gltf", rig=None,
                   defaults=None):
    """Gathers the curves in scope into a validated document (dict). Raises ExportError.

    `defaults` may give any of width_m, max_height_m, r_min_m, side (None = not given).
    """
    context = context or bpy.context
    scene = context.scene
    if axis not in AXES:
        raise ExportError(f"axis: expected one of {', '.join(AXES)}, got {axis!r}")
    file_defaults = resolve_defaults(scene, defaults)
    if rig is None:
        rig = _plain(scene["rig"]) if "rig" in scene.keys() else os.path.splitext(
            os.path.basename(bpy.data.filepath))[0]
    if not isinstance(rig, str):
        raise ExportError(f"rig = {rig!r}: expected a string (scene custom property 'rig')")

    objects = _scope_objects(scene, context.view_layer, selected_only, collection)
    for obj in objects:
        if obj.mode == "EDIT":  # edits made in Edit Mode are not in the curve data yet
            obj.update_from_editmode()
    if not objects:
        scope = f"collection {collection!r}" if collection else f"scene {scene.name!r}"
        raise ExportError(f"no curve objects to export in {scope}"
                          f"{' (selected only)' if selected_only else ''}")
    polylines = _evaluate_polylines(context, objects)

    curves = []
    for obj in objects:
        where = f"object {obj.name!r}: "
        chains = polylines[obj.name]
        if not chains:
            raise ExportError(f"{where}has no points")
        for index, (points, closed) in enumerate(chains):
            entry = {"name": obj.name if len(chains) == 1 else f"{obj.name}.{index + 1}"}
            for key in ("side", "joint"):
                value = _object_param(obj, key)
                if value is not None:
                    entry[key] = _plain(value)
            entry["points"] = [blender_to_rig(p, axis) for p in points]
            entry["closed"] = closed
            for key, _, _ in LENGTH_PARAMS:
                value = _object_param(obj, key)
                if value is not None:
                    entry[key] = check_length(key, _plain(value), where + "custom property ")
            spline = f" (spline {index})" if len(chains) > 1 else ""
            validate_curve(entry, file_defaults, f"object {obj.name!r}{spline}: ")
            curves.append(entry)

    doc = {"format": FORMAT, "version": VERSION, "rig": rig, "units": "m",
           "defaults": file_defaults, "curves": curves}
    validate_document(doc)
    return doc


def export_wrinkle_curves(path, context=None, selected_only=False, collection=None, axis="gltf",
                          rig=None, defaults=None):
    """Builds the document (see build_document), writes it to `path` and returns it.

    Raises ExportError (nothing written) when a curve is not valid.
    """
    doc = build_document(context, selected_only, collection, axis, rig, defaults)
    text = format_document(doc)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    temp_path = path + ".tmp"
    with open(temp_path, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(temp_path, path)  # no half-written file if something fails
    return doc


# --------------------------------------------------------------------------------------------
# Add-on: File > Export operator.
# --------------------------------------------------------------------------------------------

class EXPORT_OT_handcast_wrinkle_curves(bpy.types.Operator, ExportHelper):
    """Export curve objects as handcast wrinkle curves (rig space, metres)"""
    bl_idname = "export_scene.handcast_wrinkle_curves"
    bl_label = "Export handcast wrinkle curves"
    bl_options = {"PRESET"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    use_selection: BoolProperty(name="Selected Only", default=False,
                                description="Export only the selected curve objects")
    collection: StringProperty(name="Collection", default="",
                               description="Export only this collection (empty: whole scene)")
    axis: EnumProperty(name="Coordinates", default="gltf", items=(
        ("gltf", "glTF / rig (Y up)", "Undo the glTF importer: Blender (X, Y, Z) -> (X, Z, -Y)"),
        ("none", "Blender (Z up)", "Blender world coordinates as they are")))
    rig: StringProperty(name="Rig", default="",
                        description="Rig name written to the file (empty: scene property "
                                    "'rig' or the .blend name)")
    width_m: FloatProperty(name="Width (m)", default=BUILTIN_DEFAULTS["width_m"], min=1e-5,
                           max=0.05, precision=4, step=0.01,
                           description="Default influence half-width across the wrinkle")
    max_height_m: FloatProperty(name="Max height (m)", default=BUILTIN_DEFAULTS["max_height_m"],
                                min=0.0, max=0.02, precision=4, step=0.01,
                                description="Default cap on the fold height")
    r_min_m: FloatProperty(name="R min (m)", default=BUILTIN_DEFAULTS["r_min_m"], min=0.0,
                           max=0.05, precision=4, step=0.01,
                           description="Default minimum arc radius of the fold")
    side: EnumProperty(name="Side", default="palmar", items=(
        ("palmar", "Palmar", "Palm side"), ("dorsal", "Dorsal", "Back of the hand")))

    def invoke(self, context, event):
        # Start from the scene's defaults, so a scene set up once exports the same way.
        try:
            scene_defaults = resolve_defaults(context.scene)
        except ExportError:
            scene_defaults = dict(BUILTIN_DEFAULTS)
        for key, value in scene_defaults.items():
            setattr(self, key, value)
        if not self.rig and "rig" in context.scene.keys():
            self.rig = str(context.scene["rig"])
        return ExportHelper.invoke(self, context, event)

    def execute(self, context):
        defaults = {k: getattr(self, k) for k in ("width_m", "max_height_m", "r_min_m", "side")}
        try:
            doc = export_wrinkle_curves(
                self.filepath, context, selected_only=self.use_selection,
                collection=self.collection or None, axis=self.axis, rig=self.rig or None,
                defaults=defaults)
        except ExportError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Wrote {len(doc['curves'])} wrinkle curves to {self.filepath}")
        return {"FINISHED"}


def _menu_export(self, context):
    self.layout.operator(EXPORT_OT_handcast_wrinkle_curves.bl_idname,
                         text="handcast wrinkle curves (.json)")


def register():
    bpy.utils.register_class(EXPORT_OT_handcast_wrinkle_curves)
    bpy.types.TOPBAR_MT_file_export.append(_menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(_menu_export)
    bpy.utils.unregister_class(EXPORT_OT_handcast_wrinkle_curves)


# --------------------------------------------------------------------------------------------
# Command line.
# --------------------------------------------------------------------------------------------

def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog="blender -b scene.blend --python export_wrinkle_curves.py --",
        description="Export the scene's curve objects as handcast wrinkle curves.")
    parser.add_argument("--out", required=True, help="output .json")
    parser.add_argument("--selected", action="store_true", help="only selected curve objects")
    parser.add_argument("--collection", help="only this collection (and its children)")
    parser.add_argument("--axis", choices=AXES, default="gltf",
                        help="gltf: write rig (glTF, Y-up) coordinates (default); "
                             "none: Blender world coordinates")
    parser.add_argument("--rig", help="rig name for the file (default: scene property 'rig' "
                                      "or the .blend name)")
    parser.add_argument("--width-m", type=float, help="default width_m")
    parser.add_argument("--max-height-m", type=float, help="default max_height_m")
    parser.add_argument("--r-min-m", type=float, help="default r_min_m")
    parser.add_argument("--side", choices=SIDES, help="default side")
    return parser.parse_args(argv)


def main(argv):
    """Headless entry; returns the process exit status."""
    try:
        args = parse_args(argv)
    except SystemExit as e:  # argparse already printed the usage / the problem
        return int(e.code or 0)
    defaults = {"width_m": args.width_m, "max_height_m": args.max_height_m,
                "r_min_m": args.r_min_m, "side": args.side}
    try:
        doc = export_wrinkle_curves(args.out, bpy.context, selected_only=args.selected,
                                    collection=args.collection, axis=args.axis, rig=args.rig,
                                    defaults=defaults)
    except (ExportError, OSError) as e:
        print(f"export_wrinkle_curves: error: {e}", file=sys.stderr)
        return 1
    print(f"export_wrinkle_curves: wrote {len(doc['curves'])} curves to {args.out}")
    return 0


def _script_argv():
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


if __name__ == "__main__":
    script_args = _script_argv()
    if bpy.app.background or script_args:
        sys.stdout.flush()
        status = main(script_args)
        sys.stdout.flush()
        sys.stderr.flush()
        sys.exit(status)
    else:  # run from Blender's text editor: install the menu entry for this session
        register()
