#!/usr/bin/python3
"""The Blender add-on against a running mocapd (ctest: blender_addon; needs `blender`).

mocapd runs the embedded default's synthetic rig at 60 fps (filter none, to keep it light) on
ports of its own; `mocap record-bvh` records the same stream side by side. Then
    1. record.py at an endpoint nobody serves exits non-zero and says so;
    2. record.py records a few seconds into a .blend (and a JSON with the last frame's bytes and
       the armature's evaluated joint positions for it);
    3. evaluate_blend.py, in a second Blender, evaluates the saved action at every keyframe and
       imports the BVH with Blender's importer.
    4. the zip (package.py) installs and enables itself in a Blender of its own;
    5. a second mocapd with two performers (tracking.max_subjects 3): record.py --subject
       subject_2 records the second one.
Checked outside Blender: the hands of the armature (live, and the action at its last keyframe)
against forward kinematics of the last frame's bytes computed here (docs/protocol.md section 4,
then Blender's axes); one keyframe per received frame on every curve; the BVH's joints against
the action's over the frames both saw; with two performers, the armature against FK of
subject_2's pose, and away from subject_1's. Prints the figures, among them the lag of the shown
frame.

    blender_addon_test.py --blender B --mocapd D --mocap M --work-dir DIR
"""
import argparse
import base64
import json
import os
import shutil
import signal
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.normpath(os.path.join(HERE, "..", "..", "..", ".."))
sys.path.insert(0, os.path.join(SOURCE, "service", "clients", "python"))
sys.path.insert(0, os.path.dirname(HERE))
from checks import check, distance, exit_status  # noqa: E402
from mocap_subscriber import pb  # noqa: E402  (protobuf only: the FK below is this test's own)

RECORD = os.path.join(SOURCE, "service", "clients", "blender", "record.py")
EVALUATE = os.path.join(HERE, "evaluate_blend.py")
INSTALL_ZIP = os.path.join(HERE, "install_zip.py")
PACKAGE = os.path.join(SOURCE, "service", "clients", "blender", "package.py")
HANDS = ("Hand_L", "Hand_R")
HAND_TOLERANCE_M = 0.001
BVH_TOLERANCE_M = 0.001
CONFIG = """\
input:
  fps: 60
  synthetic:
    speed: 2
filter:
  kind: none
"""
# Two performers, at the rig's 30 fps. The clips take 6 s to loop (a loop puts the performer
# back at the start: someone new, with a new id), longer than Blender's start and the 2 s take.
PEOPLE_CONFIG = """\
input:
  synthetic:
    performers:
      - {clip: "${MOCAP_DATA}/clips/wave_both_hands.bvh", body_scale: 0.9}
tracking:
  max_subjects: 3
  fit_bones: false
filter:
  kind: none
"""
APART_M = 0.3

def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def quat_rotate(q, v):
    x, y, z, w = q
    conj = (-x, -y, -z, w)
    r = quat_mul(quat_mul(q, (v[0], v[1], v[2], 0.0)), conj)
    return r[:3]


def wire_fk(skeleton, pose):
    """World positions (wire frame) of every joint: docs/protocol.md, section 4."""
    translation = {j: i for i, j in enumerate(skeleton.translating_joints)}
    world_q, world_p = [], []
    for j, parent in enumerate(skeleton.parents):
        q = pose.local_rotations[j]
        q = (q.x, q.y, q.z, q.w)
        t = (pose.local_translations_m[translation[j]] if j in translation
             else skeleton.rest_offsets_m[j])
        t = (t.x, t.y, t.z)
        if parent < 0:
            world_q.append(q)
            world_p.append(t)
        else:
            r = quat_rotate(world_q[parent], t)
            world_q.append(quat_mul(world_q[parent], q))
            world_p.append(tuple(a + b for a, b in zip(r, world_p[parent])))
    return {name: p for name, p in zip(skeleton.joint_names, world_p)}


def wire_to_blender(p):
    return (p[0], -p[2], p[1])


def headless(blender):
    """Blender without a window or a sound device: the sound library would otherwise leave a
    pulse-* folder in TMPDIR, made for a PulseAudio server there is not."""
    return [blender, "--background", "--factory-startup", "-setaudio", "None"]


def run(command, **kwargs):
    print("$ " + " ".join(command), flush=True)
    return subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, **kwargs)


def check_second_subject(args, work):
    """5. Two performers: record.py --subject subject_2 follows the second, not the first."""
    data = "tcp://127.0.0.1:%d" % (args.port + 4)
    control = "tcp://127.0.0.1:%d" % (args.port + 5)
    with open(work("people.yaml"), "w") as f:
        f.write(PEOPLE_CONFIG)
    for name in ("people.blend", "people.json"):
        if os.path.exists(work(name)):
            os.remove(work(name))
    daemon = subprocess.Popen([args.mocapd, "--config", work("people.yaml"), "--data-endpoint",
                               data, "--control-endpoint", control, "--log-level", "warn"])
    try:
        recorded = run(headless(args.blender) + [
            "--python", RECORD, "--", "--endpoint", data, "--subject", "subject_2", "--seconds",
            "2", "--timeout", "30", "--out", work("people.blend"), "--json",
            work("people.json")])
    finally:
        daemon.send_signal(signal.SIGINT)
        daemon.wait(timeout=30)
    print("\n".join(l for l in recorded.stdout.splitlines() if l.startswith("record.py")))
    if recorded.returncode != 0:
        print(recorded.stdout)
        check(False, "two performers: record.py --subject subject_2 exits 0")
        return
    with open(work("people.json")) as f:
        take = json.load(f)
    last = take["last_frame"]
    frame = pb.Frame.FromString(base64.b64decode(last["frame_pb"]))
    skeleton = pb.SkeletonDef.FromString(base64.b64decode(last["skeleton_pb"]))
    poses = {p.subject: p for p in frame.subjects}
    check(take["subject"] == "subject_2" and skeleton.subject == "subject_2" and
          sorted(poses) == ["subject_1", "subject_2"],
          "two performers: the take is of %s, skeleton of %s, the last frame has %s"
          % (take["subject"], skeleton.subject, ", ".join(sorted(poses))))
    if "subject_1" not in poses or "subject_2" not in poses:
        return
    # The default skeleton for both (no bone fits), so subject_1's pose goes through it too.
    live = last["live_positions_m"]
    own = {n: wire_to_blender(p) for n, p in wire_fk(skeleton, poses["subject_2"]).items()}
    other = {n: wire_to_blender(p) for n, p in wire_fk(skeleton, poses["subject_1"]).items()}
    hand_mm = max(distance(live[h], own[h]) for h in HANDS) * 1000
    moving = [n for n, parent in zip(skeleton.joint_names, skeleton.parents)
              if parent >= 0 and n in live]  # the root joint stays at the origin
    apart_m = min(distance(live[n], other[n]) for n in moving)
    check(hand_mm <= HAND_TOLERANCE_M * 1000 and apart_m > APART_M,
          "two performers: the armature vs FK of subject_2's frame %d: hands %.4f mm <= %.1f mm; "
          "every moving joint %.2f m or more from subject_1's (> %.1f m)"
          % (frame.sequence, hand_mm, HAND_TOLERANCE_M * 1000, apart_m, APART_M))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--blender", required=True)
    parser.add_argument("--mocapd", required=True)
    parser.add_argument("--mocap", required=True)
    parser.add_argument("--work-dir", required=True)
    parser.add_argument("--port", type=int, default=31594, help="data port; control is + 1")
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    os.makedirs(args.work_dir, exist_ok=True)
    work = lambda name: os.path.join(args.work_dir, name)  # noqa: E731
    data = "tcp://127.0.0.1:%d" % args.port
    control = "tcp://127.0.0.1:%d" % (args.port + 1)
    with open(work("mocapd.yaml"), "w") as f:
        f.write(CONFIG)
    for name in ("take.blend", "take.json", "take.bvh", "eval.json", "mocap_blender.zip"):
        if os.path.exists(work(name)):
            os.remove(work(name))
    shutil.rmtree(work("user_scripts"), ignore_errors=True)
    # Every Blender below keeps its session folder (blender_XXXXXX) and any mocap_pb2 it
    # generates here, so what the scripts leave behind can be seen (checked at the end).
    tmp = work("tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    os.environ["TMPDIR"] = tmp

    # 1. Nobody there (the port below ours): a clear message and a non-zero exit.
    nobody = run(headless(args.blender) + [
        "--python", RECORD, "--", "--endpoint", "tcp://127.0.0.1:%d" % (args.port - 2),
        "--seconds", "1", "--timeout", "1", "--out", work("never.blend")])
    check(nobody.returncode != 0 and "no snapshot from tcp://127.0.0.1:%d" % (args.port - 1)
          in nobody.stdout, "record.py at an endpoint nobody serves exits %d with a message"
          % nobody.returncode)
    if nobody.returncode == 0 or "no snapshot" not in nobody.stdout:
        print(nobody.stdout)

    daemon = subprocess.Popen([args.mocapd, "--config", work("mocapd.yaml"), "--data-endpoint",
                               data, "--control-endpoint", control, "--log-level", "warn"])
    bvh = None
    try:
        bvh = subprocess.Popen([args.mocap, "record-bvh", "--data-endpoint", data,
                                "--control-endpoint", control, "--out", work("take.bvh"),
                                "--units", "m"], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        # 2. Record.
        recorded = run(headless(args.blender) + [
            "--python", RECORD, "--", "--endpoint", data, "--seconds", str(args.seconds),
            "--timeout", "30", "--out", work("take.blend"), "--json", work("take.json")])
        print("\n".join(l for l in recorded.stdout.splitlines() if l.startswith("record.py")))
        bvh.send_signal(signal.SIGINT)
        bvh_output = bvh.communicate(timeout=30)[0]
        print(bvh_output.strip())
        # 4. The zip (package.py) installs, enables and links by itself.
        packaged = run([sys.executable, PACKAGE, "--out", work("mocap_blender.zip")])
        env = dict(os.environ, BLENDER_USER_SCRIPTS=work("user_scripts"))
        installed = run(headless(args.blender) + [
            "--python", INSTALL_ZIP, "--", "--zip", work("mocap_blender.zip"), "--endpoint",
            data], env=env)
        check(packaged.returncode == 0 and installed.returncode == 0 and
              "zip add-on: enabled from " + work("user_scripts") in installed.stdout and
              "Record twice" in installed.stdout,
              "the zip installs, enables, builds the armature from its own files; Record twice "
              "writes an action")
        if installed.returncode != 0:
            print(packaged.stdout + installed.stdout)
    finally:
        if bvh is not None and bvh.poll() is None:
            bvh.kill()
        daemon.send_signal(signal.SIGINT)
        daemon.wait(timeout=30)
    if recorded.returncode != 0:
        print(recorded.stdout)
        check(False, "record.py exits 0")
        return 1
    with open(work("take.json")) as f:
        take = json.load(f)

    # 3. Evaluate the saved file and import the BVH, in a fresh Blender.
    evaluated = run(headless(args.blender) + [
        work("take.blend"), "--python", EVALUATE, "--", "--bvh", work("take.bvh"), "--out",
        work("eval.json")])
    if evaluated.returncode != 0:
        print(evaluated.stdout)
        check(False, "evaluate_blend.py exits 0")
        return 1
    with open(work("eval.json")) as f:
        ev = json.load(f)

    # The hands against FK of the last frame's bytes.
    last = take["last_frame"]
    frame = pb.Frame.FromString(base64.b64decode(last["frame_pb"]))
    skeleton = pb.SkeletonDef.FromString(base64.b64decode(last["skeleton_pb"]))
    pose = next(p for p in frame.subjects if p.subject == take["subject"])
    expected = {n: wire_to_blender(p) for n, p in wire_fk(skeleton, pose).items()}
    saved = ev["take_positions_m"][str(last["blender_frame"])]
    for label, positions in (("live armature", last["live_positions_m"]),
                             ("saved action at its last keyframe", saved)):
        hand_mm = max(distance(positions[h], expected[h]) for h in HANDS) * 1000
        all_mm = max(distance(positions[n], expected[n]) for n in positions) * 1000
        check(hand_mm <= HAND_TOLERANCE_M * 1000,
              "%s vs FK of frame %d: hands %.4f mm (all %d joints: %.4f mm) <= %.1f mm"
              % (label, frame.sequence, hand_mm, len(positions), all_mm, HAND_TOLERANCE_M * 1000))

    # One keyframe per received frame, at first_frame + sequence - first sequence.
    s0 = take["sequences"][0]
    wanted = [float(take["first_frame"] + s - s0) for s in take["sequences"]]
    curves = ev["keyframe_frames"]
    counts = sorted({len(v) for v in curves.values()})
    check(len(take["sequences"]) == take["frames_received"] and
          all(v == wanted for v in curves.values()),
          "%d frames received, %d curves with %s keyframes each, at the received frames"
          % (take["frames_received"], len(curves), "/".join(map(str, counts))))

    # The BVH of the same session against the action, over the frames both saw. record-bvh
    # started first and repeats a frame it missed, so its frame k is one sequence: find the
    # shift (least median error), and skip its repeats (frames it did not receive).
    bvh_frames = ev["bvh_positions_m"]
    repeats = {k for k in range(1, len(bvh_frames)) if bvh_frames[k] == bvh_frames[k - 1]}
    take_frames = [(int(take["first_frame"] + s - s0), s) for s in take["sequences"]]
    joints = sorted(set(bvh_frames[0]) & set(ev["take_positions_m"][str(take_frames[0][0])]))

    def errors(shift, frames):
        out = []
        for blender_frame, s in frames:
            if shift + s - s0 in repeats:
                continue
            a = ev["take_positions_m"][str(blender_frame)]
            b = bvh_frames[shift + s - s0]
            out.append(max(distance(a[j], b[j]) for j in joints))
        return out

    shifts = range(0, len(bvh_frames) - (take_frames[-1][1] - s0))
    best = min(shifts, key=lambda k: sorted(errors(k, take_frames[::10]))[len(take_frames[::10]) // 2],
               default=None)
    check(best is not None, "the BVH (%d frames) covers the take (%d frames)"
          % (len(bvh_frames), take_frames[-1][1] - s0 + 1))
    if best is not None:
        compared = errors(best, take_frames)
        check(max(compared) <= BVH_TOLERANCE_M and len(compared) >= 0.9 * len(take_frames),
              "imported BVH vs action, %d joints over %d frames (%d that record-bvh missed left "
              "out; BVH frame %d = take frame 1): max %.4f mm <= %.1f mm"
              % (len(joints), len(compared), len(take_frames) - len(compared), best + 1,
                 max(compared) * 1000, BVH_TOLERANCE_M * 1000))

    check_second_subject(args, work)
    left = sorted(os.listdir(tmp))
    check(not left, "every Blender run removes its temporary folders (%d left: %s)"
          % (len(left), ", ".join(left[:4])))

    lag = take["lag_periods"]
    print("lag of the shown frame at %.1f fps: p50 %.2f, p99 %.2f, max %.2f frame periods, %d of "
          "%d updates at 2 or more (target < 2; reported, not asserted: it is wall-clock time)"
          % (take["frame_rate_hz"], lag["p50"], lag["p99"], lag["max"], lag["at_least_2"],
             lag["n"]))
    print("missed frames: %d" % take["missed"])
    return exit_status()


if __name__ == "__main__":
    sys.exit(main())
