# SPDX-License-Identifier: MIT
"""Headless test of clients/blender/export_wrinkle_curves.py, run as a user runs Blender:

    blender -b --factory-startup --python tests/blender/test_exporter.py -- --out exported.json

It imports the real WebXR right hand (.glb) with Blender's glTF importer, draws curve objects
on it and exports them both through the exporter's Python API and through its command line (a
second Blender process on a saved .blend). It checks that the output follows the format
(configs/wrinkles/README.md, with this file's own validator), that coordinates are in the
rig's glTF space (a polyline point put at a vertex's Blender position comes out as that
vertex's glTF POSITION, read here from the .glb itself, within 1e-6 m), that cyclic splines
are closed, that object transforms and custom properties are carried over, that
--selected/--collection restrict the export, and that bad curves are refused with a message
naming the object and without writing a file.

--out receives the full API export (five curves: vertex-poly, ring-bezier, props-nurbs,
two-splines.1, two-splines.2; rig "webxr-right"), for the C++ loader test that needs it.
Exit status: 0 all passed, 1 a check failed, 77 skipped (the .glb asset is not installed; with
HANDCAST_REQUIRE_ASSETS=1 in the environment, as scripts/test.sh sets it, 1 instead).
"""

import argparse
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import traceback

import bpy
import numpy
from mathutils import Vector

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
EXPORTER = os.path.join(REPO, "clients", "blender", "export_wrinkle_curves.py")
GLB = os.path.join(REPO, "node_modules", "@webxr-input-profiles", "assets", "dist", "profiles",
                   "generic-hand", "right.glb")
SKIP = 77
TOLERANCE_M = 1e-6

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(EXPORTER))
import export_wrinkle_curves as exporter  # noqa: E402


class Results:
    def __init__(self):
        self.passed = 0
        self.failed = 0

    def check(self, name, ok, detail=""):
        if ok:
            self.passed += 1
            print(f"PASS {name}")
        else:
            self.failed += 1
            print(f"FAIL {name}{': ' + detail if detail else ''}")
        return ok


# --------------------------------------------------------------------------------------------
# Independent readers and validator (not the exporter's own).
# --------------------------------------------------------------------------------------------

def read_glb_positions(path):
    """POSITION of the first primitive of the first mesh, straight from the .glb bytes."""
    with open(path, "rb") as f:
        data = f.read()
    magic, version, _ = struct.unpack_from("<III", data, 0)
    assert magic == 0x46546C67 and version == 2, "not a glTF 2 binary"
    json_length, json_type = struct.unpack_from("<II", data, 12)
    assert json_type == 0x4E4F534A
    gltf = json.loads(data[20:20 + json_length])
    bin_offset = 20 + json_length
    _, bin_type = struct.unpack_from("<II", data, bin_offset)
    assert bin_type == 0x004E4942
    bin_start = bin_offset + 8
    accessor = gltf["accessors"][gltf["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    assert accessor["componentType"] == 5126 and accessor["type"] == "VEC3"
    view = gltf["bufferViews"][accessor["bufferView"]]
    stride = view.get("byteStride", 12)
    base = bin_start + view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    return [struct.unpack_from("<3f", data, base + i * stride) for i in range(accessor["count"])]


def format_problems(doc):
    """Problems of a document against configs/wrinkles/README.md (and the C++ loader's
    limits); an empty list when it is valid."""
    problems = []

    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    def length_ok(key, v):
        limits = {"width_m": (True, 0.05), "max_height_m": (False, 0.02),
                  "r_min_m": (False, 0.05)}
        positive, maximum = limits[key]
        return number(v) and (v > 0 if positive else v >= 0) and v <= maximum

    if not isinstance(doc, dict):
        return ["not an object"]
    extra = set(doc) - {"format", "version", "rig", "units", "defaults", "curves", "comment"}
    if extra:
        problems.append(f"unknown fields {sorted(extra)}")
    if doc.get("format") != "handcast-wrinkle-curves":
        problems.append("format")
    if type(doc.get("version")) is not int or doc.get("version") != 1:
        problems.append("version")
    if doc.get("units") != "m":
        problems.append("units")
    if "rig" in doc and not isinstance(doc["rig"], str):
        problems.append("rig")
    defaults = doc.get("defaults", {})
    for key, v in defaults.items():
        if key == "side":
            if v not in ("palmar", "dorsal"):
                problems.append("defaults.side")
        elif key not in ("width_m", "max_height_m", "r_min_m") or not length_ok(key, v):
            problems.append(f"defaults.{key}")
    curves = doc.get("curves")
    if not isinstance(curves, list):
        return problems + ["curves"]
    for i, c in enumerate(curves):
        where = f"curves[{i}]"
        extra = set(c) - {"name", "side", "joint", "points", "closed", "width_m",
                          "max_height_m", "r_min_m", "comment"}
        if extra:
            problems.append(f"{where}: unknown fields {sorted(extra)}")
        side = c.get("side", defaults.get("side"))
        if side not in ("palmar", "dorsal"):
            problems.append(f"{where}.side")
        closed = c.get("closed", False)
        if not isinstance(closed, bool):
            problems.append(f"{where}.closed")
        pts = c.get("points", [])
        if len(pts) < (3 if closed else 2) or not all(
                isinstance(p, list) and len(p) == 3 and all(number(x) and abs(x) <= 100
                                                            for x in p) for p in pts):
            problems.append(f"{where}.points")
        elif sum(math.dist(a, b) for a, b in zip(pts, pts[1:])) <= 0:
            problems.append(f"{where}.points: zero length")
        for key in ("width_m", "max_height_m", "r_min_m"):
            v = c.get(key, defaults.get(key))
            if v is None or not length_ok(key, v):
                problems.append(f"{where}.{key}")
        for key in ("name", "joint"):
            if key in c and not isinstance(c[key], str):
                problems.append(f"{where}.{key}")
    return problems


def to_rig(co):
    """Blender (X, Y, Z) -> glTF (X, Z, -Y): the inverse of the glTF importer's mapping."""
    return (co[0], co[2], -co[1])


def far(a, b):
    return max(abs(x - y) for x, y in zip(a, b))


# --------------------------------------------------------------------------------------------
# Scene.
# --------------------------------------------------------------------------------------------

VERTEX_INDICES = (0, 137, 512, 911, 1359)
RING_RADIUS = 0.01
PROPS = {"width_m": 0.0025, "max_height_m": 0.0007, "r_min_m": 0.0004, "side": "dorsal",
         "joint": "index-finger-phalanx-intermediate"}


def new_curve_object(name, kind, points, cyclic=False, collection=None):
    data = bpy.data.curves.new(name, "CURVE")
    data.dimensions = "3D"
    spline = data.splines.new(kind)
    spline.points.add(len(points) - 1)
    for point, co in zip(spline.points, points):
        point.co = (*co, 1.0)
    spline.use_cyclic_u = cyclic
    obj = bpy.data.objects.new(name, data)
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def build_scene():
    """The hand, four curve objects on it; returns what the checks need."""
    numpy.bool = bool  # Debian's Blender 3.4.1 glTF importer still uses numpy.bool
    bpy.ops.import_scene.gltf(filepath=GLB)
    hand = next(o for o in bpy.data.objects if o.type == "MESH" and o.parent is not None
                and o.parent.type == "ARMATURE")
    vertex_points = [tuple(hand.matrix_world @ hand.data.vertices[i].co) for i in VERTEX_INDICES]

    # A poly spline through known vertices; no custom properties (uses the defaults).
    new_curve_object("vertex-poly", "POLY", vertex_points)

    # A cyclic Bezier circle, moved and rotated, with a bevel that must not be exported.
    bpy.ops.curve.primitive_bezier_circle_add(radius=RING_RADIUS, location=(0.03, -0.05, 0.01),
                                              rotation=(0.3, 0.2, 0.1))
    ring = bpy.context.active_object
    ring.name = "ring-bezier"
    ring.data.bevel_depth = 0.001
    ring.data.resolution_u = 12

    # A NURBS spline (endpoint knots: it starts and ends on its end points) with properties.
    nurbs = new_curve_object("props-nurbs", "NURBS", [(0.02 + 0.004 * i, -0.08, 0.002 * (i % 2))
                                                      for i in range(5)])
    nurbs.data.splines[0].order_u = 4
    nurbs.data.splines[0].use_endpoint_u = True
    for key, value in PROPS.items():
        nurbs[key] = value

    # One object, two splines: two curves.
    two = new_curve_object("two-splines", "POLY", [(0.0, -0.1, 0.0), (0.01, -0.1, 0.0)])
    second = two.data.splines.new("POLY")
    second.points.add(2)
    for point, co in zip(second.points, [(0.0, -0.11, 0.0), (0.005, -0.11, 0.001),
                                         (0.01, -0.11, 0.0)]):
        point.co = (*co, 1.0)

    scene = bpy.context.scene
    scene["width_m"] = 0.0033  # scene defaults, overridden in part by the caller
    scene["side"] = "palmar"
    return hand, vertex_points, ring, nurbs


def expect_error(results, name, fn, *needles):
    try:
        fn()
    except exporter.ExportError as e:
        message = str(e)
        return results.check(name, all(n in message for n in needles),
                             f"message {message!r} lacks {needles}")
    return results.check(name, False, "no ExportError raised")


# --------------------------------------------------------------------------------------------
# Checks.
# --------------------------------------------------------------------------------------------

def run(results, out_path, temp):
    positions = read_glb_positions(GLB)
    hand, vertex_points, ring, nurbs = build_scene()
    by_name = lambda doc: {c["name"]: c for c in doc["curves"]}  # noqa: E731

    # Full export through the API.
    api_path = os.path.join(temp, "api.json")
    doc = exporter.export_wrinkle_curves(api_path, rig="webxr-right",
                                         defaults={"max_height_m": 0.0009})
    with open(api_path, encoding="utf-8") as f:
        written = json.load(f)
    results.check("api: file equals the returned document", written == doc)
    problems = format_problems(written)
    results.check("api: file follows the format", not problems, "; ".join(problems))
    curves = by_name(written)
    # (In the scope's order: objects of the scene collection, then of its children.)
    results.check("api: only curve objects, one entry per spline",
                  sorted(curves) == ["props-nurbs", "ring-bezier", "two-splines.1",
                                     "two-splines.2", "vertex-poly"], str(list(curves)))
    results.check("api: defaults = caller, then scene, then built-in",
                  written["defaults"] == {"width_m": 0.0033, "max_height_m": 0.0009,
                                          "r_min_m": 0.0005, "side": "palmar"},
                  str(written["defaults"]))
    results.check("api: rig name", written["rig"] == "webxr-right")

    poly = curves["vertex-poly"]["points"]
    ok = len(poly) == len(VERTEX_INDICES)
    worst = max((far(p, positions[i]) for p, i in zip(poly, VERTEX_INDICES)), default=1.0)
    results.check("axis gltf: point at a vertex's Blender position == its glTF POSITION",
                  ok and worst <= TOLERANCE_M, f"worst {worst:.3g} m over {len(poly)} points")
    results.check("axis gltf: open poly spline is not closed",
                  curves["vertex-poly"]["closed"] is False)
    results.check("defaults: a curve without properties carries none",
                  not set(curves["vertex-poly"]) & {"width_m", "max_height_m", "r_min_m",
                                                    "side", "joint"})

    ring_entry = curves["ring-bezier"]
    results.check("bezier: cyclic spline is closed", ring_entry["closed"] is True)
    results.check("bezier: 4 segments x resolution 12 points, bevel ignored",
                  len(ring_entry["points"]) == 48, str(len(ring_entry["points"])))
    centre = to_rig(ring.matrix_world.translation)
    normal = to_rig((ring.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))).normalized())
    radii = [math.dist(p, centre) for p in ring_entry["points"]]
    off_plane = max(abs(sum((a - b) * n for a, b, n in zip(p, centre, normal)))
                    for p in ring_entry["points"])
    results.check("bezier: world transform applied (points on the moved, rotated circle)",
                  max(abs(r - RING_RADIUS) for r in radii) < 2e-3 * RING_RADIUS
                  and off_plane < TOLERANCE_M, f"radii {min(radii):.6f}..{max(radii):.6f}, "
                  f"off plane {off_plane:.3g}")
    first = to_rig(ring.matrix_world @ ring.data.splines[0].bezier_points[0].co)
    results.check("bezier: first point is the first control point",
                  far(ring_entry["points"][0], first) <= TOLERANCE_M)

    props = curves["props-nurbs"]
    results.check("properties: width/height/R_min/side/joint carried over",
                  all(props.get(k) == v for k, v in PROPS.items()),
                  str({k: props.get(k) for k in PROPS}))
    ends = [to_rig(nurbs.matrix_world @ p.co.to_3d())
            for p in (nurbs.data.splines[0].points[0], nurbs.data.splines[0].points[-1])]
    results.check("nurbs: evaluated (more points than controls), endpoints interpolated",
                  len(props["points"]) > 5 and far(props["points"][0], ends[0]) <= TOLERANCE_M
                  and far(props["points"][-1], ends[1]) <= TOLERANCE_M,
                  f"{len(props['points'])} points")
    results.check("two splines: 2 and 3 points",
                  [len(curves[n]["points"]) for n in ("two-splines.1", "two-splines.2")]
                  == [2, 3])

    # --axis none: Blender coordinates as they are.
    doc_none = exporter.build_document(axis="none", rig="x")
    none_poly = by_name(doc_none)["vertex-poly"]["points"]
    results.check("axis none: Blender world coordinates",
                  max(far(p, q) for p, q in zip(none_poly, vertex_points)) <= TOLERANCE_M)

    # --selected and --collection.
    for obj in bpy.context.scene.objects:
        obj.select_set(obj.name == "ring-bezier")
    selected = exporter.build_document(selected_only=True, rig="x")
    results.check("selected: only the selected curve",
                  [c["name"] for c in selected["curves"]] == ["ring-bezier"])
    subset = bpy.data.collections.new("subset")
    bpy.context.scene.collection.children.link(subset)
    subset.objects.link(nurbs)
    in_collection = exporter.build_document(collection="subset", rig="x")
    results.check("collection: only the collection's curves",
                  [c["name"] for c in in_collection["curves"]] == ["props-nurbs"])
    expect_error(results, "collection: unknown name refused",
                 lambda: exporter.build_document(collection="nope"), "nope")

    # Bad curves: refused, the object named, nothing written.
    bad_path = os.path.join(temp, "bad.json")
    single = new_curve_object("bad-single", "POLY", [(0.0, 0.0, 0.0)])
    expect_error(results, "validation: 1-point spline refused, object named",
                 lambda: exporter.export_wrinkle_curves(bad_path), "bad-single", "point")
    bpy.data.objects.remove(single)
    dup = new_curve_object("bad-zero", "POLY", [(0.01, 0.0, 0.0), (0.01, 0.0, 0.0)])
    expect_error(results, "validation: zero-length polyline refused, object named",
                 lambda: exporter.export_wrinkle_curves(bad_path), "bad-zero", "zero length")
    bpy.data.objects.remove(dup)
    for key, value, needle in (("width_m", -0.001, "width_m"), ("side", "palm", "side"),
                               ("max_height_m", float("nan"), "max_height_m")):
        wrong = new_curve_object("bad-prop", "POLY", [(0.0, 0.0, 0.0), (0.01, 0.0, 0.0)])
        wrong[key] = value
        expect_error(results, f"validation: bad {key} refused, object named",
                     lambda: exporter.export_wrinkle_curves(bad_path), "bad-prop", needle)
        bpy.data.objects.remove(wrong)
    results.check("validation: nothing written on failure", not os.path.exists(bad_path))

    # The add-on's operator (File > Export), as the menu entry runs it.
    exporter.register()
    try:
        op_path = os.path.join(temp, "operator.json")
        status = bpy.ops.export_scene.handcast_wrinkle_curves(
            filepath=op_path, use_selection=True, rig="webxr-right", width_m=0.0031)
        ok = status == {"FINISHED"} and os.path.exists(op_path)
        if ok:
            with open(op_path, encoding="utf-8") as f:
                op_doc = json.load(f)
            ok = (not format_problems(op_doc)
                  and [c["name"] for c in op_doc["curves"]] == ["ring-bezier"]
                  and op_doc["defaults"]["width_m"] == 0.0031)
        results.check("operator: exports the selection with its defaults", ok, str(status))
        status = bpy.ops.export_scene.handcast_wrinkle_curves(
            filepath=os.path.join(temp, "none.json"), collection="nope")
    except RuntimeError as e:  # the operator reports errors; bpy raises them in background
        status = str(e)
    finally:
        exporter.unregister()
    results.check("operator: an error is reported, not raised past the operator",
                  "nope" in str(status) or status == {"CANCELLED"}, str(status))

    # The command line, in a second Blender, on the saved scene: --selected honoured.
    for obj in bpy.context.scene.objects:
        obj.select_set(obj.name in ("vertex-poly", "props-nurbs"))
    blend = os.path.join(temp, "saved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    cli_path = os.path.join(temp, "cli.json")
    run_cli = [bpy.app.binary_path, "-b", blend, "--python", EXPORTER, "--"]
    proc = subprocess.run(run_cli + ["--out", cli_path, "--selected", "--rig", "webxr-right"],
                          capture_output=True, text=True, timeout=300)
    if results.check("cli: exit status 0", proc.returncode == 0,
                     f"{proc.returncode}: {proc.stderr.strip()[-500:]}"):
        with open(cli_path, encoding="utf-8") as f:
            cli = json.load(f)
        problems = format_problems(cli)
        results.check("cli: file follows the format", not problems, "; ".join(problems))
        cli_curves = by_name(cli)
        results.check("cli: --selected honoured",
                      sorted(cli_curves) == ["props-nurbs", "vertex-poly"], str(list(cli_curves)))
        results.check("cli: same curves as the API",
                      all(cli_curves[n] == curves[n] for n in cli_curves))
        results.check("cli: defaults from the saved scene's properties",
                      cli["defaults"] == {"width_m": 0.0033, "max_height_m": 0.001,
                                          "r_min_m": 0.0005, "side": "palmar"},
                      str(cli["defaults"]))
    proc = subprocess.run(run_cli + ["--out", os.path.join(temp, "x.json"), "--collection",
                                     "nope"], capture_output=True, text=True, timeout=300)
    results.check("cli: failure exits non-zero with a message",
                  proc.returncode != 0 and "nope" in proc.stderr,
                  f"{proc.returncode}: {proc.stderr.strip()[-300:]}")

    # The file the C++ loader test reads.
    os.replace(api_path, out_path)
    print(f"wrote {out_path}")


def main(argv):
    parser = argparse.ArgumentParser(prog="blender -b --factory-startup --python "
                                          "test_exporter.py --")
    parser.add_argument("--out", required=True, help="where to write the full export")
    args = parser.parse_args(argv)
    out_path = os.path.abspath(args.out)
    if os.path.exists(out_path):
        os.remove(out_path)  # never leave a stale file for the C++ test
    if not os.path.exists(GLB):
        if os.environ.get("HANDCAST_REQUIRE_ASSETS") == "1":
            print(f"FAIL required (HANDCAST_REQUIRE_ASSETS=1): {GLB} not installed (npm install)")
            return 1
        print(f"SKIP: {GLB} not installed (npm install)")
        return SKIP
    results = Results()
    with tempfile.TemporaryDirectory(prefix="handcast-blender-") as temp:
        try:
            run(results, out_path, temp)
        except Exception:  # an unexpected error is a failure, with its traceback
            traceback.print_exc()
            results.check("no unexpected exception", False)
    print(f"{results.passed} passed, {results.failed} failed")
    if results.failed and os.path.exists(out_path):
        os.remove(out_path)
    return 1 if results.failed else 0


if __name__ == "__main__":
    status = main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [])
    sys.stdout.flush()
    sys.exit(status)
