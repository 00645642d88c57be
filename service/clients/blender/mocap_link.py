"""The Blender side of the mocapd link: an armature built from a SkeletonDef, posed from Frames,
and recorded into an action. Used by the add-on (__init__.py, from a modal timer) and by the
headless entry point (record.py, from a loop).

The wire code is the Python subscriber's (service/clients/python/mocap_subscriber.py, bundled
beside this file in the add-on's zip). Axes: the wire is right-handed, Y up, metres; Blender is
right-handed, Z up, metres, a subject at rest facing -Y (docs/protocol.md, section 7):
    position   (x, y, z)    -> (x, -z, y)
    quaternion (x, y, z, w) -> (x, -z, y, w)
applied to rest offsets, translations and every joint's local rotation alike.

Pose of a bone. A joint's target transform in the armature's space is M_j = M_parent * L_j,
L_j = [R_j | t_j] its parent_from_joint (t_j: the animated translation, else the rest offset
o_j). Blender composes pose_j = pose_parent * rest_parent^-1 * rest_j * basis_j, with rest_j =
[B_j | head_j] the bone's rest matrix and head_j - head_parent = o_j. Posing the bone's frame as
M_j * [B_j | 0] gives
    basis_j = [B_j^-1 R_j B_j | B_j^-1 (t_j - o_j)]
so the bones may point anywhere at rest (here: at their first child) and FK still matches.
"""
import array
import os
import shutil
import sys
import time
import traceback

import bpy
from mathutils import Matrix, Quaternion, Vector


def run_and_exit(main):
    """Runs a headless script's main() and ends Blender with its status. Blender ignores a
    script's exit status unless the script ends the process itself, and os._exit skips Blender's
    own clean-up, so the session's temporary folder (bpy.app.tempdir, /tmp/blender_XXXXXX) is
    removed here: each run used to leave one behind."""
    status = 0
    try:
        main()
    except SystemExit as e:
        status = 0 if e.code is None else e.code if isinstance(e.code, int) else 1
    except Exception:
        traceback.print_exc()
        status = 1
    sys.stdout.flush()
    sys.stderr.flush()
    session_tmp = os.path.normpath(bpy.app.tempdir) if bpy.app.tempdir else ""
    if os.path.basename(session_tmp).startswith("blender_"):
        shutil.rmtree(session_tmp, ignore_errors=True)
    os._exit(status)


def _import_subscriber():
    here = os.path.dirname(os.path.realpath(__file__))
    # The zip bundles mocap_subscriber.py and mocap_pb2.py beside this file; the repository
    # has it in service/clients/python (and mocap_pb2 is compiled from proto/ at run time).
    for folder in (here, os.path.join(here, "..", "python")):
        if os.path.exists(os.path.join(folder, "mocap_subscriber.py")):
            folder = os.path.normpath(folder)
            if folder not in sys.path:
                sys.path.insert(0, folder)
            break
    import mocap_subscriber
    return mocap_subscriber


subscriber = _import_subscriber()
pb = subscriber.pb


def control_endpoint_for(data_endpoint):
    """mocapd's defaults put the control ROUTER on the data port + 1."""
    head, sep, port = data_endpoint.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError("endpoint '%s': expected tcp://HOST:PORT" % data_endpoint)
    return "%s:%d" % (head, int(port) + 1)


def position_to_blender(v):
    return Vector((v.x, -v.z, v.y))


def rotation_to_blender(q):
    return Quaternion((q.w, q.x, -q.z, q.y))


class Rig:
    """An armature object built from a SkeletonDef: one bone per joint (End Sites give their
    parent bone its tail), named after the joints."""

    def __init__(self, skeleton, name=None, collection=None):
        self.skeleton = skeleton
        self.subject = skeleton.subject
        self.revision = skeleton.revision
        n = len(skeleton.joint_names)
        parents = list(skeleton.parents)
        offsets = [position_to_blender(v) for v in skeleton.rest_offsets_m]
        heads = []
        for j in range(n):
            heads.append(offsets[j] + (heads[parents[j]] if parents[j] >= 0 else Vector()))
        self.joints = [j for j in range(n) if not skeleton.end_sites[j]]
        translating = {joint: i for i, joint in enumerate(skeleton.translating_joints)}
        self.translation_index = [translating.get(j, -1) for j in range(n)]
        self.offsets = offsets

        name = name or "mocap_" + skeleton.subject
        data = bpy.data.armatures.new(name)
        self.object = bpy.data.objects.new(name, data)
        (collection or bpy.context.scene.collection).objects.link(self.object)
        self.object["mocap_subject"] = skeleton.subject
        self.object["mocap_skeleton_revision"] = skeleton.revision

        children = {j: [c for c in range(n) if parents[c] == j] for j in range(n)}
        view_layer = bpy.context.view_layer
        previous_active = view_layer.objects.active
        view_layer.objects.active = self.object
        bpy.ops.object.mode_set(mode="EDIT")
        edit = {}
        for j in self.joints:
            bone = data.edit_bones.new(skeleton.joint_names[j])
            bone.head = heads[j]
            bone.tail = heads[j] + self._tail_direction(j, parents, offsets, children)
            if parents[j] >= 0:
                bone.parent = edit[parents[j]]
            bone.use_connect = False
            edit[j] = bone
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous_active
        # Rest orientations as Blender computed them from head, tail and roll.
        self.bone_names = [skeleton.joint_names[j] for j in self.joints]
        self.rest_rotation = {}
        for j in self.joints:
            b = data.bones[skeleton.joint_names[j]].matrix_local.to_quaternion()
            self.rest_rotation[j] = b
            pose_bone = self.object.pose.bones[skeleton.joint_names[j]]
            pose_bone.rotation_mode = "QUATERNION"

    @staticmethod
    def _tail_direction(j, parents, offsets, children):
        for c in children[j]:
            if offsets[c].length > 1e-3:
                return offsets[c].copy()
        # A tip (zero-length End Site): continue the parent bone's direction.
        if parents[j] >= 0 and offsets[j].length > 1e-3:
            return offsets[j].normalized() * max(0.05, 0.5 * offsets[j].length)
        return Vector((0.0, 0.0, 0.1))

    def basis(self, pose):
        """Per bone (in self.joints order): (basis quaternion, basis location) for a SubjectPose."""
        out = []
        for j in self.joints:
            r = rotation_to_blender(pose.local_rotations[j])
            i = self.translation_index[j]
            t = position_to_blender(pose.local_translations_m[i]) if i >= 0 else self.offsets[j]
            b = self.rest_rotation[j]
            b_inv = b.conjugated()
            out.append((b_inv @ r @ b, b_inv @ (t - self.offsets[j])))
        return out

    def apply(self, pose):
        bones = self.object.pose.bones
        for name, (rotation, location) in zip(self.bone_names, self.basis(pose)):
            bone = bones[name]
            bone.rotation_quaternion = rotation
            bone.location = location

    def joint_positions(self, depsgraph=None):
        """World positions (metres) of every bone's head: the evaluated pose."""
        depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
        evaluated = self.object.evaluated_get(depsgraph)
        world = evaluated.matrix_world
        return {b.name: list(world @ b.head) for b in evaluated.pose.bones}


class Take:
    """Frames buffered while recording; written into an action at stop (one keyframe per
    received frame, at Blender frame first_frame + sequence - first sequence)."""

    def __init__(self, rig, first_frame=1):
        self.rig = rig
        self.first_frame = first_frame
        self.first_sequence = None
        self.sequences = []
        self.values = []  # per frame: per bone w, x, y, z of the quaternion, then the location

    def add(self, frame, pose):
        if self.first_sequence is None:
            self.first_sequence = frame.sequence
        self.sequences.append(frame.sequence)
        # Flat arrays, not mathutils objects: a take of minutes would otherwise hold millions
        # of objects that Python's cyclic GC walks, stalling the live pose (measured: one
        # 120 ms pause per few hundred frames).
        values = array.array("d")
        for rotation, location in self.rig.basis(pose):
            values.extend(rotation)
            values.extend(location)
        self.values.append(values)

    def frame_of(self, sequence):
        return self.first_frame + (sequence - self.first_sequence)

    def to_action(self, name=None):
        rig = self.rig
        action = bpy.data.actions.new(name or "%s_take" % rig.subject)
        frames = [float(self.frame_of(s)) for s in self.sequences]
        for b, bone_name in enumerate(rig.bone_names):
            for path, size, start in (("rotation_quaternion", 4, 0), ("location", 3, 4)):
                for k in range(size):
                    curve = action.fcurves.new('pose.bones["%s"].%s' % (bone_name, path),
                                               index=k, action_group=bone_name)
                    curve.keyframe_points.add(len(frames))
                    co = []
                    i = 7 * b + start + k
                    for f, values in zip(frames, self.values):
                        co += (f, values[i])
                    curve.keyframe_points.foreach_set("co", co)
                    for point in curve.keyframe_points:
                        point.interpolation = "LINEAR"
                    curve.update()
        if rig.object.animation_data is None:
            rig.object.animation_data_create()
        rig.object.animation_data.action = action
        return action


class Link:
    """A subscriber plus the rig of one subject. update() drains the socket, poses the rig with
    the newest frame (older ones only go to the take when recording) and returns that frame."""

    def __init__(self, endpoint, control_endpoint=None, server_key=None, subject="",
                 snapshot_timeout_s=5.0):
        self.sub = subscriber.Subscriber(endpoint, control_endpoint or control_endpoint_for(endpoint),
                                         server_key, snapshot_timeout_s)
        self.subject = subject
        self.rig = None
        self.take = None
        self.frames_received = 0  # frames with the subject since connecting
        self.recorded = 0
        self.applied = None       # the Frame the rig shows
        self.applied_pose = None  # its SubjectPose
        self.fps = self.sub.info.frame_rate_hz or 30.0

    def subjects(self):
        return sorted(self.sub.skeletons)

    def _pose_of(self, frame):
        for pose in frame.subjects:
            if not self.subject or pose.subject == self.subject:
                return pose
        return None

    def _ensure_rig(self, pose):
        if self.rig is not None and self.rig.revision == pose.skeleton_revision:
            return True
        skeleton = self.sub.skeletons.get(pose.subject)
        if skeleton is None or skeleton.revision != pose.skeleton_revision:
            return False  # the new definition is on its way
        if self.rig is not None and self.take is not None:
            self.stop_recording()  # a take holds one skeleton
        self.subject = pose.subject
        self.rig = Rig(skeleton)
        return True

    def update(self, timeout_ms=0):
        newest = None
        for frame, _missed in self.sub.poll(timeout_ms):
            pose = self._pose_of(frame)
            if pose is None or not self._ensure_rig(pose):
                continue
            self.frames_received += 1
            if self.take is not None:
                self.take.add(frame, pose)
            newest = (frame, pose)
        if newest is None:
            return None
        self.rig.apply(newest[1])
        self.applied, self.applied_pose = newest
        return newest[0]

    def start_recording(self):
        """The take starts with the frame shown now; frames_received counts from it."""
        if self.rig is None:
            raise RuntimeError("no frame of subject '%s' yet: nothing to record onto"
                               % (self.subject or "(first)"))
        self.take = Take(self.rig)
        self.take.add(self.applied, self.applied_pose)
        self.frames_received = 1

    def stop_recording(self):
        take, self.take = self.take, None
        if take is None or not take.sequences:
            return None
        action = take.to_action()
        scene = bpy.context.scene
        scene.render.fps = max(1, int(round(self.fps)))
        scene.frame_start = take.first_frame
        scene.frame_end = take.frame_of(take.sequences[-1])
        return action, take

    def close(self):
        self.sub.close()


def lag_periods(frame, fps, now_ns=None):
    """How old the applied frame is when shown, in frame periods: (now - publish time) * fps.
    Both clocks are CLOCK_REALTIME; on another host correct by the time-sync offset."""
    now_ns = time.time_ns() if now_ns is None else now_ns
    return (now_ns - frame.publish_time_ns) * fps / 1e9


def fix_bvh_importer():
    """Debian's Blender 3.4 runs on Python 3.11, where open(path, 'rU') raises ValueError, and
    its BVH importer (io_anim_bvh.import_bvh.read_bvh) opens files that way. Shadows `open` in
    that module only, dropping the 'U'. Harmless where the importer is already fixed."""
    import builtins
    try:
        from io_anim_bvh import import_bvh
    except ImportError:
        return

    def open_without_u(file, mode="r", *args, **kwargs):
        return builtins.open(file, mode.replace("U", ""), *args, **kwargs)

    import_bvh.open = open_without_u
