"""Headless recording from mocapd into a .blend file:

    blender --background --python service/clients/blender/record.py -- \\
        --endpoint tcp://127.0.0.1:5570 --seconds 5 --out take.blend [--subject NAME]

Connects (snapshot over the control socket, data port + 1 unless --control-endpoint), builds
the subject's armature (Blender axes: Z up, metres), records --seconds of frames into an action
(one keyframe per received frame) and saves the file. Exit status 0 on success, 1 when the
endpoint does not answer within --timeout or no frame of the subject arrives, 2 on bad
arguments. --json writes what was received (frames, sequences, lag, the last frame's bytes and
the armature's evaluated joint positions for it) for tests and measurements.
"""
import argparse
import base64
import json
import os
import sys
import time

import bpy

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
import mocap_link  # noqa: E402


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    parser = argparse.ArgumentParser(prog="record.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--endpoint", default="tcp://127.0.0.1:5570", help="mocapd's PUB endpoint")
    parser.add_argument("--control-endpoint", help="mocapd's ROUTER endpoint (default: port + 1)")
    parser.add_argument("--server-key", metavar="FILE",
                        help="mocapd's CURVE public key file (when it binds beyond loopback)")
    parser.add_argument("--subject", default="", help="subject to record (default: the first)")
    parser.add_argument("--seconds", type=float, required=True, help="how long to record")
    parser.add_argument("--out", required=True, help=".blend file to write")
    parser.add_argument("--timeout", type=float, default=5.0,
                        help="seconds to wait for the server and for the first frame")
    parser.add_argument("--json", help="also write a JSON report of the take here")
    parser.add_argument("--update-hz", type=float, default=0.0,
                        help="update at this rate, as the add-on's modal timer does (default: "
                             "as soon as a frame arrives)")
    return parser.parse_args(argv)


def fail(message, status=1):
    print("record.py: " + message, file=sys.stderr, flush=True)
    sys.exit(status)


def percentile(values, p):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(p / 100.0 * len(ordered)))] if ordered else None


def main():
    args = parse_args()
    if args.seconds <= 0:
        fail("--seconds must be positive", 2)
    server_key = None
    try:
        if args.server_key:
            server_key = mocap_link.subscriber.read_server_key(args.server_key)
        link = mocap_link.Link(args.endpoint, args.control_endpoint, server_key, args.subject,
                               snapshot_timeout_s=args.timeout)
    except (OSError, ValueError, TimeoutError) as e:
        fail(str(e))
    if args.subject and args.subject not in link.subjects():
        fail("no subject '%s' at %s (subjects: %s)"
             % (args.subject, args.endpoint, ", ".join(link.subjects()) or "none"))

    # An empty scene: the factory startup's cube, camera and light are not part of the take.
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)

    deadline = time.monotonic() + args.timeout
    while link.rig is None:
        if time.monotonic() > deadline:
            fail("no frame of %s from %s within %g s"
                 % ("subject '%s'" % args.subject if args.subject else "any subject",
                    args.endpoint, args.timeout))
        link.update(timeout_ms=100)
    link.start_recording()
    print("record.py: recording %s (%d bones) at %.1f fps for %g s"
          % (link.subject, len(link.rig.joints), link.fps, args.seconds), flush=True)

    # The loop a modal timer runs, as fast as frames come: drain, pose with the newest frame,
    # evaluate the depsgraph (what a redraw does), note how old the shown frame is.
    lags = []
    ticks = 0
    end = time.monotonic() + args.seconds
    next_progress = time.monotonic() + 1.0
    period_s = 1.0 / args.update_hz if args.update_hz > 0 else 0.0
    next_tick = time.monotonic()
    while time.monotonic() < end:
        if period_s:
            next_tick += period_s
            time.sleep(max(0.0, next_tick - time.monotonic()))
            frame = link.update(timeout_ms=0)
        else:
            frame = link.update(timeout_ms=5)
        if frame is None:
            continue
        ticks += 1
        bpy.context.view_layer.update()
        lags.append(mocap_link.lag_periods(frame, link.fps))
        if time.monotonic() >= next_progress:
            next_progress += 1.0
            print("record.py: %d frames, %d missed, lag %.2f frame periods"
                  % (link.frames_received, link.sub.missed, lags[-1]), flush=True)

    live_positions = link.rig.joint_positions()
    last = link.applied
    skeleton = link.rig.skeleton
    action, take = link.stop_recording()
    curves = action.fcurves
    keyframes = [len(c.keyframe_points) for c in curves]
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.out))
    p50, p99 = percentile(lags, 50), percentile(lags, 99)
    print("record.py: %s: action %s, %d frames received (%d missed), %d keyframes per curve, "
          "frames %d-%d; lag of the shown frame p50 %.2f p99 %.2f max %.2f frame periods, "
          "%d of %d updates at 2 or more"
          % (args.out, action.name, link.frames_received, link.sub.missed, min(keyframes),
             bpy.context.scene.frame_start, bpy.context.scene.frame_end, p50, p99, max(lags),
             sum(lag >= 2 for lag in lags), len(lags)),
          flush=True)
    if args.json:
        report = {
            "subject": link.subject,
            "frame_rate_hz": link.fps,
            "frames_received": link.frames_received,
            "missed": link.sub.missed,
            "sequences": take.sequences,
            "first_frame": take.first_frame,
            "action": action.name,
            "keyframes_per_curve": {"min": min(keyframes), "max": max(keyframes),
                                    "curves": len(curves)},
            "ticks": ticks,
            "lag_periods": {"p50": p50, "p99": p99, "max": max(lags), "n": len(lags),
                            "at_least_2": sum(lag >= 2 for lag in lags),
                            "values": lags},
            "last_frame": {
                "sequence": last.sequence,
                "frame_pb": base64.b64encode(last.SerializeToString()).decode(),
                "skeleton_pb": base64.b64encode(skeleton.SerializeToString()).decode(),
                "blender_frame": take.frame_of(last.sequence),
                "live_positions_m": live_positions,
            },
        }
        with open(args.json, "w") as f:
            json.dump(report, f)
    link.close()


mocap_link.run_and_exit(main)
