#!/usr/bin/python3
"""A mocapd subscriber in Python: what docs/protocol.md describes, in ~150 lines.

Needs Debian's python3-zmq and python3-protobuf, and mocap_pb2 (generated from
proto/mocap.proto: `protoc --python_out=DIR -I proto proto/mocap.proto`; when it cannot be
imported this script runs protoc itself into a temporary folder).

    python3 service/clients/python/mocap_subscriber.py                      # loopback defaults
    python3 service/clients/python/mocap_subscriber.py --frames 100 --unity # Unity coordinates

Clone pattern: subscribe first, then ask the control socket for a snapshot (server info,
skeletons, last frame and its sequence); frames at or before the snapshot's sequence are
dropped, a sequence jump is a gap, a new instance id a restarted daemon (snapshot again).
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

import zmq

HERE = os.path.dirname(os.path.abspath(__file__))
PROTO_DIR = os.path.join(HERE, "..", "..", "..", "proto")


def import_mocap_pb2():
    try:
        import mocap_pb2  # noqa: F401  (on PYTHONPATH already)
        return mocap_pb2
    except ImportError:
        pass
    out = tempfile.mkdtemp(prefix="mocap_pb2_")
    subprocess.run(["protoc", "--python_out=" + out, "-I", PROTO_DIR,
                    os.path.join(PROTO_DIR, "mocap.proto")], check=True)
    sys.path.insert(0, out)
    import mocap_pb2
    return mocap_pb2


pb = import_mocap_pb2()


def split(message):
    """One ZeroMQ frame = topic + b'\\0' + protobuf bytes."""
    topic, sep, payload = message.partition(b"\0")
    return (topic.decode(), payload) if sep else (None, None)


def to_unity(v):
    """Wire (right-handed, Y up, metres) -> Unity (left-handed, Y up, metres): mirror X."""
    return (-v[0], v[1], v[2])


def to_unity_quat(q):
    """Rotation under the same mirror: x, y, z, w -> x, -y, -z, w."""
    return (q[0], -q[1], -q[2], q[3])


class Subscriber:
    def __init__(self, data_endpoint, control_endpoint):
        self.ctx = zmq.Context.instance()
        self.sub = self.ctx.socket(zmq.SUB)
        self.sub.setsockopt(zmq.SUBSCRIBE, b"")  # all topics; or b"frame\0" etc.
        self.sub.setsockopt(zmq.RCVHWM, 100)
        self.sub.connect(data_endpoint)
        self.control_endpoint = control_endpoint
        self.dealer = None
        self.request_id = 0
        self.instance_id = None
        self.last_sequence = 0
        self.skeletons = {}
        self.info = None
        self.missed = 0
        self.restarts = 0
        self.snapshot()

    def snapshot(self, timeout_s=5.0):
        """Asks for a snapshot; frames arriving meanwhile stay queued on the SUB socket."""
        if self.dealer is not None:
            self.dealer.close(linger=0)
        self.dealer = self.ctx.socket(zmq.DEALER)
        self.dealer.connect(self.control_endpoint)
        self.request_id += 1
        request = pb.ControlRequest(request_id=self.request_id)
        request.snapshot.SetInParent()
        self.dealer.send(request.SerializeToString())
        if not self.dealer.poll(int(timeout_s * 1000)):
            raise TimeoutError("no snapshot from " + self.control_endpoint)
        reply = pb.ControlReply()
        reply.ParseFromString(self.dealer.recv())
        snap = reply.snapshot
        self.info = snap.info
        self.instance_id = snap.info.instance_id
        self.skeletons = {s.subject: s for s in snap.skeletons}
        self.last_sequence = snap.sequence
        print("synced with instance %016x: %s source, %.1f fps, subjects %s, sequence %d"
              % (self.instance_id, snap.info.source, snap.info.frame_rate_hz,
                 list(self.skeletons), snap.sequence), flush=True)

    def frames(self):
        """Yields (frame, missed_before) forever, handling gaps, restarts and skeletons."""
        while True:
            topic, payload = split(self.sub.recv())
            if topic is None:
                continue
            if topic == "heartbeat":
                hb = pb.Heartbeat.FromString(payload)
                if hb.instance_id != self.instance_id:
                    self.restart()
            elif topic.startswith("skeleton/"):
                skeleton = pb.SkeletonDef.FromString(payload)
                self.skeletons[skeleton.subject] = skeleton
            elif topic == "frame":
                frame = pb.Frame.FromString(payload)
                if frame.instance_id != self.instance_id:
                    self.restart()
                    continue
                if frame.sequence <= self.last_sequence:
                    continue  # already in the snapshot
                missed = frame.sequence - self.last_sequence - 1
                self.missed += missed
                self.last_sequence = frame.sequence
                yield frame, missed

    def restart(self):
        self.restarts += 1
        print("new daemon instance: re-syncing", flush=True)
        self.snapshot()


TRACKING = {v: k for k, v in pb.TrackingState.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data-endpoint", default="tcp://127.0.0.1:5570")
    parser.add_argument("--control-endpoint", default="tcp://127.0.0.1:5571")
    parser.add_argument("--frames", type=int, default=0, help="stop after this many frames (0: Ctrl-C)")
    parser.add_argument("--unity", action="store_true", help="print positions in Unity coordinates")
    args = parser.parse_args()

    subscriber = Subscriber(args.data_endpoint, args.control_endpoint)
    count = 0
    try:
        for frame, missed in subscriber.frames():
            count += 1
            for pose in frame.subjects:
                skeleton = subscriber.skeletons.get(pose.subject)
                root = (pose.root_translation_m.x, pose.root_translation_m.y, pose.root_translation_m.z)
                # The animated translation of the first translating joint below the root
                # (Hips on the bundled skeleton) is where the body is.
                if len(pose.local_translations_m) > 1:
                    t = pose.local_translations_m[1]
                    root = (t.x, t.y, t.z)
                if args.unity:
                    root = to_unity(root)
                moving = skeleton.joint_names[skeleton.translating_joints[-1]] if skeleton else "?"
                print("seq %d frame %d %s %s %s at (%.3f, %.3f, %.3f) m, %d joints%s"
                      % (frame.sequence, frame.frame_number, pose.subject,
                         TRACKING.get(pose.tracking, "?"), moving, root[0], root[1], root[2],
                         len(pose.local_rotations),
                         ", %d missed before" % missed if missed else ""), flush=True)
            if args.frames and count >= args.frames:
                break
    except KeyboardInterrupt:
        pass
    print("%d frames, %d missed, %d restarts" % (count, subscriber.missed, subscriber.restarts))
    return 0 if count > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
