"""Runs inside Blender on a .blend that record.py saved: evaluates the recorded action at each
of its keyframes and a BVH file (imported with Blender's own importer, Y up -> Z up) at each of
its frames, and writes every bone head's world position (metres) to JSON for the test.

    blender --background take.blend --python evaluate_blend.py -- --bvh take.bvh --out eval.json
"""
import argparse
import json
import os
import sys

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "..",
                                "service", "clients", "blender"))
import mocap_link  # noqa: E402


def heads(obj):
    world = obj.matrix_world
    return {b.name: list(world @ b.head) for b in obj.pose.bones}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--bvh", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(sys.argv[sys.argv.index("--") + 1:])
    scene = bpy.context.scene
    take = next(o for o in scene.objects if o.type == "ARMATURE" and "mocap_subject" in o)
    action = take.animation_data.action
    curves = {"%s[%d]" % (c.data_path, c.array_index): [p.co[0] for p in c.keyframe_points]
              for c in action.fcurves}
    frames = sorted({int(round(f)) for keys in curves.values() for f in keys})
    take_positions = {}
    for f in frames:
        scene.frame_set(f)
        take_positions[f] = heads(take)

    mocap_link.fix_bvh_importer()
    bpy.ops.import_anim.bvh(filepath=os.path.abspath(args.bvh), global_scale=1.0,
                            frame_start=1, use_fps_scale=False, update_scene_fps=False,
                            update_scene_duration=True, rotate_mode="NATIVE",
                            axis_forward="-Z", axis_up="Y")
    bvh = bpy.context.view_layer.objects.active
    bvh_action = bvh.animation_data.action
    first, last = (int(round(v)) for v in bvh_action.frame_range)
    take.animation_data.action = None  # only the BVH needs evaluating from here on
    bvh_positions = []
    for f in range(first, last + 1):
        scene.frame_set(f)
        bvh_positions.append(heads(bvh))
    with open(args.out, "w") as out:
        json.dump({"keyframe_frames": curves,
                   "take_positions_m": take_positions,
                   "bvh_first_frame": first,
                   "bvh_positions_m": bvh_positions}, out)


mocap_link.run_and_exit(main)
