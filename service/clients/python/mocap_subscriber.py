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

Several people: `skeletons` maps the subjects tracked now to their definitions. A subject that
appears sends its definition ("skeleton/<subject>") and then a SubjectEvent APPEARED on
"subject" before the first frame that carries it; after its last frame comes LOST, and its
definition is dropped here. ServerInfo ("info", re-sent when the subjects change) is
authoritative: a definition it no longer lists is dropped too.
"""
import argparse
import os
import shutil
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
    # Generated into a temporary folder and imported from it; once imported the module needs
    # its file no more, so the folder goes at once (an exit that skips clean-up, as Blender's
    # os._exit, must not leave it behind).
    out = tempfile.mkdtemp(prefix="mocap_pb2_")
    try:
        subprocess.run(["protoc", "--python_out=" + out, "-I", PROTO_DIR,
                        os.path.join(PROTO_DIR, "mocap.proto")], check=True)
        sys.path.insert(0, out)
        try:
            import mocap_pb2
        finally:
            sys.path.remove(out)
    finally:
        shutil.rmtree(out, ignore_errors=True)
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


def read_server_key(path):
    """The server's CURVE public key (Z85, 40 characters) from a key file: ZeroMQ's certificate
    layout (`public-key = "..."`, as `mocap keygen` writes server.pub) or a bare 40-character
    line. Raises ValueError naming the file when there is none."""
    with open(path) as f:
        for number, line in enumerate(f, 1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            if text.startswith("public-key"):
                key = text.partition("=")[2].strip().strip('"')
                if len(key) != 40:
                    raise ValueError("%s:%d: public-key: expected 40 Z85 characters, got %d"
                                     % (path, number, len(key)))
                return key
            if len(text) == 40 and "=" not in text:
                return text
    raise ValueError("%s: no public key (neither a public-key line nor a bare 40-character line)"
                     % path)


class Subscriber:
    """Clone-pattern client. Blocking use: `for frame, missed in s.frames()`. Event-loop use
    (a UI timer): `s.poll()` returns every frame that has arrived, without waiting.

    server_key: the server's CURVE public key (Z85) when mocapd binds beyond loopback.
    on_subject: called with each SubjectEvent (APPEARED / LOST) after `skeletons` follows it."""

    def __init__(self, data_endpoint, control_endpoint, server_key=None, snapshot_timeout_s=5.0,
                 on_subject=None):
        self.ctx = zmq.Context.instance()
        self.server_key = server_key
        self.client_keys = zmq.curve_keypair() if server_key else None
        self.sub = self._socket(zmq.SUB)
        self.sub.setsockopt(zmq.SUBSCRIBE, b"")  # all topics; or b"frame\0" etc.
        self.sub.setsockopt(zmq.RCVHWM, 100)
        self.sub.connect(data_endpoint)
        self.control_endpoint = control_endpoint
        self.dealer = None
        self.request_id = 0
        self.instance_id = None
        self.last_sequence = 0
        self.last_frame = None  # the snapshot's last frame (None before the first)
        self.skeletons = {}
        self.info = None
        self.on_subject = on_subject
        self.subject_events = 0
        self.missed = 0
        self.restarts = 0
        self.last_message_time = time.monotonic()
        self.snapshot(snapshot_timeout_s)

    def _socket(self, kind):
        socket = self.ctx.socket(kind)
        socket.setsockopt(zmq.LINGER, 0)
        if self.server_key:
            socket.curve_serverkey = self.server_key.encode()
            socket.curve_publickey, socket.curve_secretkey = self.client_keys
        return socket

    def close(self):
        for socket in (self.sub, self.dealer):
            if socket is not None:
                socket.close(linger=0)
        self.sub = self.dealer = None

    def snapshot(self, timeout_s=5.0):
        """Asks for a snapshot; frames arriving meanwhile stay queued on the SUB socket."""
        if self.dealer is not None:
            self.dealer.close(linger=0)
        self.dealer = self._socket(zmq.DEALER)
        # Requests go only to a completed connection (not queued for one whose CURVE handshake
        # may be refused): until there is one, send waits, within the timeout below.
        self.dealer.setsockopt(zmq.IMMEDIATE, 1)
        self.dealer.connect(self.control_endpoint)
        self.request_id += 1
        request = pb.ControlRequest(request_id=self.request_id)
        request.snapshot.SetInParent()
        # Without a connection (a CURVE handshake refused, nothing listening) send blocks: the
        # send and the reply share the timeout. (Before, a refused handshake could leave send
        # blocked for ever.)
        deadline = time.monotonic() + timeout_s
        self.dealer.setsockopt(zmq.SNDTIMEO, int(timeout_s * 1000))
        try:
            self.dealer.send(request.SerializeToString())
            ready = self.dealer.poll(max(0, int((deadline - time.monotonic()) * 1000)))
        except zmq.Again:
            ready = False
        if not ready:
            raise TimeoutError("no snapshot from %s within %g s (is mocapd running there%s?)"
                               % (self.control_endpoint, timeout_s,
                                  ", with this CURVE key" if self.server_key
                                  else ", and does it need a CURVE server key"))
        reply = pb.ControlReply()
        reply.ParseFromString(self.dealer.recv())
        snap = reply.snapshot
        self.info = snap.info
        self.instance_id = snap.info.instance_id
        self.skeletons = {s.subject: s for s in snap.skeletons}
        self.last_sequence = snap.sequence
        self.last_frame = snap.last_frame if snap.HasField("last_frame") else None
        self.last_message_time = time.monotonic()
        print("synced with instance %016x: %s source, %.1f fps, subjects %s, sequence %d"
              % (self.instance_id, snap.info.source, snap.info.frame_rate_hz,
                 list(self.skeletons), snap.sequence), flush=True)

    def poll(self, timeout_ms=0):
        """Every frame received so far, as [(frame, missed_before)], oldest first: waits up to
        timeout_ms (-1: forever) for the first message, then drains the socket without
        waiting. Handles heartbeats, skeletons, gaps and restarts like frames()."""
        out = []
        if not self.sub.poll(timeout_ms):
            return out
        while True:
            try:
                message = self.sub.recv(zmq.NOBLOCK)
            except zmq.Again:
                return out
            self.last_message_time = time.monotonic()
            topic, payload = split(message)
            if topic is None:
                continue
            if topic == "heartbeat":
                hb = pb.Heartbeat.FromString(payload)
                if hb.instance_id != self.instance_id:
                    self.restart()
            elif topic.startswith("skeleton/"):
                skeleton = pb.SkeletonDef.FromString(payload)
                self.skeletons[skeleton.subject] = skeleton
            elif topic == "subject":
                event = pb.SubjectEvent.FromString(payload)
                if event.instance_id not in (0, self.instance_id):
                    continue  # another daemon's: its heartbeat or frames restart us
                if event.kind == pb.SubjectEvent.LOST:
                    self.skeletons.pop(event.subject, None)
                self.subject_events += 1
                if self.on_subject:
                    self.on_subject(event)
            elif topic == "info":
                info = pb.ServerInfo.FromString(payload)
                if info.instance_id != self.instance_id:
                    continue
                self.info = info
                for subject in [s for s in self.skeletons if s not in info.subjects]:
                    del self.skeletons[subject]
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
                out.append((frame, missed))

    def frames(self):
        """Yields (frame, missed_before) forever, handling gaps, restarts and skeletons."""
        while True:
            for frame, missed in self.poll(-1):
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
    parser.add_argument("--server-key", metavar="FILE",
                        help="mocapd's CURVE public key file (when it binds beyond loopback)")
    parser.add_argument("--frames", type=int, default=0, help="stop after this many frames (0: Ctrl-C)")
    parser.add_argument("--unity", action="store_true", help="print positions in Unity coordinates")
    args = parser.parse_args()

    try:
        server_key = read_server_key(args.server_key) if args.server_key else None
        subscriber = Subscriber(args.data_endpoint, args.control_endpoint, server_key)
    except (OSError, ValueError, TimeoutError) as e:
        print("mocap_subscriber: %s" % e, file=sys.stderr)
        return 1
    def print_subject(event):
        print("subject %s %s at frame %d (tracked: %s)"
              % (event.subject, "appeared" if event.kind == pb.SubjectEvent.APPEARED else "lost",
                 event.frame_number, ", ".join(sorted(subscriber.skeletons)) or "none"), flush=True)

    subscriber.on_subject = print_subject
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
