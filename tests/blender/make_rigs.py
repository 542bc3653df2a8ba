# SPDX-License-Identifier: MIT
"""Makes hand rigs the way users bring them, with Blender headless from the WebXR right hand:

    blender -b --factory-startup --python tests/blender/make_rigs.py -- --out DIR

It imports node_modules/.../generic-hand/right.glb with Blender's glTF importer (bone
heuristic BLENDER: every bone keeps its node's frame, turned by one rotation for all bones, so
one axes triple fits the rig), gives the flat joint list of the asset its WebXR hierarchy (the
wrist above five chains) and writes:

  DIR/mixamo-cm.dae, DIR/mixamo-cm.fbx  Mixamo names (mixamorig:RightHand,
      mixamorig:RightHandIndex1 .. 4, mixamorig:RightHandThumb1 .. 4), no finger metacarpals
      (their weights go to the hand, as Mixamo's rigs have none), modelled in centimetres under
      a root scaled 0.01 (the mesh and bones 100 times the asset's size, the root node 0.01).
  DIR/rigify.glb  Rigify deform-bone names (DEF-hand.R, DEF-palm.01.R .. 04.R for the
      metacarpals, DEF-thumb.01.R .. 04.R, DEF-f_index.01.R .. 04.R), in metres.
  DIR/rigify-subdiv2.glb  the same, subdivided twice (Catmull-Clark, weights interpolated;
      about 28k vertices): the rig the import time is measured on.

The rest pose is the asset's: deforming the same pose on these rigs and on
configs/rigs/webxr-right.json gives the same surface (tests/blender/imported_rigs_test.sh).
Exit status: 0 written, 1 failed, 77 skipped (the .glb asset is not installed; with
HANDCAST_REQUIRE_ASSETS=1 in the environment, 1 instead).
"""

import argparse
import os
import sys
import traceback

import bpy
import numpy
from mathutils import Matrix

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
GLB = os.path.join(REPO, "node_modules", "@webxr-input-profiles", "assets", "dist", "profiles",
                   "generic-hand", "right.glb")
SKIP = 77

FINGERS = ["thumb", "index", "middle", "ring", "pinky"]
MIXAMO_FINGER = {"thumb": "Thumb", "index": "Index", "middle": "Middle", "ring": "Ring",
                 "pinky": "Pinky"}


def chain(finger):
    """The WebXR joints of a finger, from the wrist out."""
    if finger == "thumb":
        return ["thumb-metacarpal", "thumb-phalanx-proximal", "thumb-phalanx-distal", "thumb-tip"]
    p = finger + "-finger-"
    return [p + "metacarpal", p + "phalanx-proximal", p + "phalanx-intermediate",
            p + "phalanx-distal", p + "tip"]


def webxr_parent(name):
    for f in FINGERS:
        c = chain(f)
        if name in c:
            i = c.index(name)
            return "wrist" if i == 0 else c[i - 1]
    return None


def mixamo_names():
    names = {"wrist": "mixamorig:RightHand"}
    for f in FINGERS:
        c = chain(f)
        if f != "thumb":
            c = c[1:]  # the metacarpal is merged into the hand
        for i, j in enumerate(c):
            names[j] = "mixamorig:RightHand%s%d" % (MIXAMO_FINGER[f], i + 1)
    return names


def rigify_names():
    names = {"wrist": "DEF-hand.R"}
    for f in FINGERS:
        c = chain(f)
        if f != "thumb":
            names[c[0]] = "DEF-palm.%02d.R" % FINGERS.index(f)
            c = c[1:]
        for i, j in enumerate(c):
            names[j] = ("DEF-thumb.%02d.R" if f == "thumb" else "DEF-f_" + f + ".%02d.R") % (i + 1)
    return names


def load_hand():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    numpy.bool = bool  # Debian's Blender 3.4.1 glTF importer still uses numpy.bool
    bpy.ops.import_scene.gltf(filepath=GLB, bone_heuristic="BLENDER")
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    mesh = next(o for o in bpy.data.objects if o.type == "MESH")
    arm.data.pose_position = "REST"
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    eb = arm.data.edit_bones
    for b in eb:
        p = webxr_parent(b.name)
        if p is not None:
            b.use_connect = False
            b.parent = eb[p]
    bpy.ops.object.mode_set(mode="OBJECT")
    return arm, mesh


def merge_metacarpals(arm, mesh):
    """Moves each finger metacarpal's weights to the wrist and removes the bone."""
    wrist = mesh.vertex_groups["wrist"]
    for f in FINGERS[1:]:
        meta = chain(f)[0]
        g = mesh.vertex_groups.get(meta)
        if g is not None:
            for v in mesh.data.vertices:
                for ge in v.groups:
                    if ge.group == g.index and ge.weight > 0.0:
                        wrist.add([v.index], ge.weight, "ADD")
            mesh.vertex_groups.remove(g)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    eb = arm.data.edit_bones
    for f in FINGERS[1:]:
        meta = eb[chain(f)[0]]
        for child in list(meta.children):
            child.parent = eb["wrist"]
        eb.remove(meta)
    bpy.ops.object.mode_set(mode="OBJECT")


def rename(arm, mesh, names):
    for old, new in names.items():
        if old in arm.data.bones:
            arm.data.bones[old].name = new
        g = mesh.vertex_groups.get(old)
        if g is not None:  # Blender renames the groups with the bones; older ones may not
            g.name = new


def to_centimetres(arm, mesh):
    """The data 100 times larger, under a root node scaled 0.01: the same hand in metres."""
    roots = [o for o in bpy.data.objects if o.parent is None]
    for o in roots:
        o.matrix_world = Matrix.Scale(100.0, 4) @ o.matrix_world
    bpy.ops.object.select_all(action="DESELECT")
    for o in (arm, mesh):
        o.select_set(True)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.transform_apply(location=True, rotation=False, scale=True)
    root = bpy.data.objects.new("HandRoot", None)
    bpy.context.scene.collection.objects.link(root)
    root.scale = (0.01, 0.01, 0.01)
    for o in roots:
        o.parent = root
        o.matrix_parent_inverse = Matrix.Identity(4)
    bpy.context.view_layer.update()


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if not os.path.isfile(GLB):
        print("make_rigs: %s not installed (scripts/setup.sh)" % GLB)
        return 1 if os.environ.get("HANDCAST_REQUIRE_ASSETS") == "1" else SKIP
    os.makedirs(args.out, exist_ok=True)

    arm, mesh = load_hand()
    merge_metacarpals(arm, mesh)
    rename(arm, mesh, mixamo_names())
    to_centimetres(arm, mesh)
    bpy.ops.wm.collada_export(filepath=os.path.join(args.out, "mixamo-cm.dae"))
    bpy.ops.export_scene.fbx(filepath=os.path.join(args.out, "mixamo-cm.fbx"),
                             object_types={"ARMATURE", "MESH", "EMPTY"}, add_leaf_bones=False,
                             bake_anim=False, use_armature_deform_only=False,
                             apply_scale_options="FBX_SCALE_NONE", axis_forward="-Z",
                             axis_up="Y")

    arm, mesh = load_hand()
    rename(arm, mesh, rigify_names())
    bpy.ops.export_scene.gltf(filepath=os.path.join(args.out, "rigify.glb"), export_format="GLB",
                              export_animations=False)
    # The same hand subdivided twice (Catmull-Clark, weights interpolated): the import-time rig.
    mod = mesh.modifiers.new("subdivide", "SUBSURF")
    mod.levels = 2
    bpy.context.view_layer.objects.active = mesh
    bpy.ops.object.modifier_move_to_index(modifier="subdivide", index=0)
    bpy.ops.object.modifier_apply(modifier="subdivide")
    bpy.ops.export_scene.gltf(filepath=os.path.join(args.out, "rigify-subdiv2.glb"),
                              export_format="GLB", export_animations=False)
    for f in ("mixamo-cm.dae", "mixamo-cm.fbx", "rigify.glb", "rigify-subdiv2.glb"):
        print("make_rigs: wrote %s (%d bytes)" % (os.path.join(args.out, f),
                                                 os.path.getsize(os.path.join(args.out, f))))
    return 0


if __name__ == "__main__":
    try:
        status = main()
    except Exception:  # noqa: BLE001 - any failure is the test's failure
        traceback.print_exc()
        status = 1
    sys.stdout.flush()
    os._exit(status)
