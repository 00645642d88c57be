"""Runs inside Blender: installs the add-on's zip (package.py) into BLENDER_USER_SCRIPTS,
enables it, checks that it runs from the zip's own files (subscriber and mocap_pb2 bundled),
then connects to --endpoint and builds the subject's armature. Prints `zip add-on: ...`.

    blender --background --factory-startup --python install_zip.py -- --zip Z --endpoint E
"""
import argparse
import os
import shutil
import sys
import time

import bpy


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--zip", required=True)
    parser.add_argument("--endpoint", required=True)
    args = parser.parse_args(sys.argv[sys.argv.index("--") + 1:])
    bpy.ops.preferences.addon_install(filepath=os.path.abspath(args.zip), overwrite=True)
    bpy.ops.preferences.addon_enable(module="mocap_blender")
    import mocap_blender
    folder = os.path.dirname(mocap_blender.__file__)
    link_module = mocap_blender.mocap_link
    bundled = [m.__file__ for m in (link_module, link_module.subscriber, link_module.pb)]
    assert all(os.path.dirname(f) == folder for f in bundled), bundled
    assert hasattr(bpy.ops.mocap, "connect") and hasattr(bpy.ops.mocap, "record")
    link = link_module.Link(args.endpoint, snapshot_timeout_s=30)
    deadline = time.monotonic() + 30
    while link.rig is None and time.monotonic() < deadline:
        link.update(100)
    assert link.rig is not None, "no frame"
    # The Record button's operator, twice, on this link (the Connect operator's modal timer
    # needs a window, which --background has not).
    mocap_blender._link = link
    assert bpy.ops.mocap.record() == {"FINISHED"} and link.take is not None
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        link.update(5)
    assert bpy.ops.mocap.record() == {"FINISHED"} and link.take is None
    action = link.rig.object.animation_data.action
    keys = {len(c.keyframe_points) for c in action.fcurves}
    assert keys == {link.frames_received}, (keys, link.frames_received)
    assert bpy.ops.mocap.disconnect() == {"FINISHED"} and mocap_blender._link is None
    print("zip add-on: enabled from %s, %d bones for %s, Record twice: %s with %d keyframes"
          % (folder, len(link.rig.joints), link.subject, action.name, link.frames_received),
          flush=True)


def leave(status):
    # As mocap_link.run_and_exit, which this script does not import: it checks that the add-on
    # runs from the zip's own copy of it. os._exit skips Blender's clean-up of its session folder.
    sys.stdout.flush()
    sys.stderr.flush()
    if os.path.basename(os.path.normpath(bpy.app.tempdir)).startswith("blender_"):
        shutil.rmtree(bpy.app.tempdir, ignore_errors=True)
    os._exit(status)


try:
    main()
except Exception:
    import traceback
    traceback.print_exc()
    leave(1)
leave(0)
