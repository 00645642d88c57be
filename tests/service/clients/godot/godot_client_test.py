#!/usr/bin/python3
"""The Godot client against a running mocapd (ctest: godot_client; needs `godot3-server`).

mocapd runs the embedded default's synthetic rig at 60 fps (filter none, to keep it light) on
ports of its own, with the viewer's WebSocket on its own loopback port. Then
    1. the client at an endpoint nobody serves exits non-zero and says so;
    2. the client follows the stream for a few seconds (service/clients/godot/main.gd) and
       writes its Skeleton's bones in world space, with the server's positions_m of the last
       frame it applied; with a subject the server lacks, it exits non-zero and says so;
    3. the client starts before mocapd and mocapd restarts under it: it connects once the
       server is up, reconnects after the restart and follows the new instance.
Checked: the bones (hands first) against the server's forward kinematics of the applied frame
to 1 mm; frames received against the frames the server published over the same window (the
client keeps up); the lag of the applied frame (printed; only a loose bound is asserted, as it
is wall-clock time on a shared machine). Prints MEASURE lines.

    godot_client_test.py --godot G --mocapd D --mocap M --work-dir DIR [--port 47610]
"""
import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.normpath(os.path.join(HERE, "..", "..", "..", ".."))
PROJECT = os.path.join(SOURCE, "service", "clients", "godot")
sys.path.insert(0, os.path.dirname(HERE))
from checks import check, distance, exit_status  # noqa: E402
HANDS = ("Hand_L", "Hand_R")
TOLERANCE_M = 0.001
MIN_RECEIVED_RATIO = 0.85  # frames received / frames the server published in the window
LAG_TARGET_PERIODS = 2.0  # issue 14's target for p50: reported
LAG_BOUND_PERIODS = 4.0  # asserted: a client that applies old frames, not a loaded machine
CONFIG = """\
input:
  fps: 60
  synthetic:
    speed: 2
filter:
  kind: none
publish:
  data_endpoint: tcp://127.0.0.1:{data}
  control_endpoint: tcp://127.0.0.1:{control}
viewer:
  listen: 127.0.0.1:{viewer}
logging:
  level: warn
  stats_interval_s: 0
"""
# Godot 3.2 reads LANG only, and refuses "C" (an error line at every start).
GODOT_ENV = dict(os.environ, LANG="en_US.UTF-8")
GODOT_ENV.pop("LC_ALL", None)

class Godot:
    """godot3-server running main.gd headless; output collected when it ends."""

    def __init__(self, godot, args):
        command = [godot, "--path", PROJECT, "--"] + args
        print("$ " + " ".join(command), flush=True)
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True, env=GODOT_ENV)

    def wait(self, timeout):
        if self.process.returncode is not None:
            return self
        try:
            self.output = self.process.communicate(timeout=timeout)[0]
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.output = self.process.communicate()[0] + "\n(killed after %d s)" % timeout
        self.returncode = self.process.returncode
        return self

    def client_lines(self):
        return "\n".join(l for l in self.output.splitlines() if l.startswith("godot client"))


class Mocapd:
    def __init__(self, mocapd, mocap, config, ports):
        self.mocap = mocap
        self.ports = ports
        self.process = subprocess.Popen([mocapd, "--config", config])

    def viewer_clients(self):
        text = subprocess.run(
            [self.mocap, "status", "--json", "--control-endpoint",
             "tcp://127.0.0.1:%d" % self.ports["control"], "--data-endpoint",
             "tcp://127.0.0.1:%d" % self.ports["data"]],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, timeout=30).stdout
        try:
            return int(json.loads(text).get("viewer", {}).get("clients", 0))
        except ValueError:
            return -1  # not up yet

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode


def check_pose(take, label):
    """The Skeleton's bones against the server's positions_m of the frame it applied last."""
    bones, server = take["bones"], take["positions_m"]
    missing = sorted(set(server) - set(bones))
    check(len(server) > 20 and not missing and all(h in server for h in HANDS),
          "%s: %d bones, one per joint of the server's skeleton%s"
          % (label, len(bones), " (missing: %s)" % ", ".join(missing) if missing else ""))
    if missing or not all(h in server for h in HANDS):
        return
    hand_mm = max(distance(bones[h], server[h]) for h in HANDS) * 1000
    all_mm = max(distance(bones[n], server[n]) for n in server) * 1000
    check(hand_mm <= TOLERANCE_M * 1000 and all_mm <= TOLERANCE_M * 1000,
          "%s: the Skeleton vs the server's positions of frame %d: hands %.4f mm, all %d bones "
          "%.4f mm (<= %.1f mm)"
          % (label, take["sequence"], hand_mm, len(server), all_mm, TOLERANCE_M * 1000))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--godot", required=True)
    parser.add_argument("--mocapd", required=True)
    parser.add_argument("--mocap", required=True)
    parser.add_argument("--work-dir", required=True)
    parser.add_argument("--port", type=int, default=0,
                        help="data port; control + 1, viewer + 2; + 3 is left unserved "
                             "(0: four ports the system says are free)")
    parser.add_argument("--seconds", type=float, default=4.0)
    args = parser.parse_args()
    os.makedirs(args.work_dir, exist_ok=True)
    work = lambda name: os.path.join(args.work_dir, name)  # noqa: E731
    if args.port:
        chosen = [args.port + i for i in range(4)]
    else:
        # Fixed ports in the ephemeral range can be taken by any client's outgoing connection
        # (ZeroMQ, a browser) on a busy machine: ask the system for free ones instead.
        sockets = [socket.socket() for _ in range(4)]
        for sock in sockets:
            sock.bind(("127.0.0.1", 0))
        chosen = [sock.getsockname()[1] for sock in sockets]
        for sock in sockets:
            sock.close()
    ports = {"data": chosen[0], "control": chosen[1], "viewer": chosen[2]}
    endpoint = "ws://127.0.0.1:%d/ws" % ports["viewer"]
    with open(work("mocapd.yaml"), "w") as f:
        f.write(CONFIG.format(**ports))
    for name in ("never.json", "take.json", "restart.json"):
        if os.path.exists(work(name)):
            os.remove(work(name))

    # 1. Nobody there: a clear message and a non-zero exit, no output file.
    nobody_endpoint = "ws://127.0.0.1:%d/ws" % chosen[3]
    nobody = Godot(args.godot, ["--endpoint", nobody_endpoint, "--seconds", "1", "--timeout",
                                "1", "--out", work("never.json")]).wait(60)
    check(nobody.returncode not in (0, None) and
          "no frame applied from %s within 1.0 s: nothing received (could not connect" %
          nobody_endpoint in nobody.output and not os.path.exists(work("never.json")),
          "at an endpoint nobody serves: exit %s with a message" % nobody.returncode)
    if nobody.returncode == 0 or "could not connect" not in nobody.output:
        print(nobody.output)

    # 2. Follow the stream.
    daemon = Mocapd(args.mocapd, args.mocap, work("mocapd.yaml"), ports)
    try:
        take_run = Godot(args.godot, ["--endpoint", endpoint, "--seconds", str(args.seconds),
                                      "--timeout", "30", "--out", work("take.json")])
        take_run.wait(120)
        # A subject the server does not have: a message naming it and the server's subjects.
        no_subject = Godot(args.godot, ["--endpoint", endpoint, "--subject", "nobody",
                                        "--seconds", "1", "--timeout", "2", "--out",
                                        work("never.json")]).wait(60)
    finally:
        code = daemon.stop()
    print(take_run.client_lines())
    check(no_subject.returncode not in (0, None) and
          "frames received, but none for subject 'nobody' (the server lists [actor])"
          in no_subject.output and not os.path.exists(work("never.json")),
          "--subject nobody: exit %s with a message" % no_subject.returncode)
    if no_subject.returncode == 0 or "none for subject" not in no_subject.output:
        print(no_subject.output)
    check(code == 0, "mocapd stopped cleanly (exit %s)" % code)
    check(take_run.returncode == 0 and os.path.exists(work("take.json")),
          "the client follows the stream and exits 0 (exit %s)" % take_run.returncode)
    if take_run.returncode != 0 or not os.path.exists(work("take.json")):
        print(take_run.output)
    else:
        with open(work("take.json")) as f:
            take = json.load(f)
        check_pose(take, "live")
        w = take["window"]
        published = w["last_sequence"] - w["first_sequence"]
        ratio = w["frames_received"] / published if published > 0 else 0.0
        rate = take["frame_rate_hz"]
        print("MEASURE godot frames: %.1f frames/s received over %.2f s (stream %.1f fps; %d of "
              "the %d frames the server published in the window); %d received in all, %d "
              "applied, %d skipped for a newer one in the same engine frame; engine capped at "
              "%d fps, %d engine frames"
              % (w["frames_per_s"], w["seconds"], rate, w["frames_received"], published,
                 take["frames_received"], take["frames_applied"], take["frames_skipped"],
                 take["engine_target_fps"], take["engine_frames"]))
        check(abs(rate - 60.0) < 0.5 and ratio >= MIN_RECEIVED_RATIO,
              "frames received keep the stream's rate: %.3f of the published frames (>= %.2f)"
              % (ratio, MIN_RECEIVED_RATIO))
        check(take["frames_applied"] + take["frames_skipped"] == take["frames_received"],
              "every frame received is applied or superseded by a newer one in the same engine "
              "frame")
        lag, periods = take["lag_ms"], take["lag_periods"]
        print("MEASURE godot lag of the applied frame (publish to applied, %d frames): p50 %.2f "
              "ms = %.2f periods, p99 %.2f ms = %.2f, max %.2f ms = %.2f periods; target p50 < "
              "%.0f periods: %s (clock offset %d ns applied, estimate %d ns, round trip %d ns)"
              % (lag["n"], lag["p50"], periods["p50"], lag["p99"], periods["p99"], lag["max"],
                 periods["max"], LAG_TARGET_PERIODS,
                 "met" if periods["p50"] < LAG_TARGET_PERIODS else "NOT met",
                 take["clock"]["offset_ns"], take["clock"]["estimate_ns"],
                 take["clock"]["round_trip_ns"]))
        check(0.0 <= periods["p50"] < LAG_BOUND_PERIODS,
              "lag p50 %.2f periods < %.0f (a sanity bound: wall-clock time on a shared machine)"
              % (periods["p50"], LAG_BOUND_PERIODS))

    # 3. The client first, then mocapd, restarted under it.
    restart_run = Godot(args.godot, ["--endpoint", endpoint, "--seconds", "1", "--timeout",
                                     "60", "--min-instances", "2", "--out",
                                     work("restart.json")])
    codes = []
    for instance in range(2):
        time.sleep(1.0)
        daemon = Mocapd(args.mocapd, args.mocap, work("mocapd.yaml"), ports)
        try:
            deadline = time.monotonic() + 30
            while daemon.viewer_clients() < 1 and time.monotonic() < deadline:
                time.sleep(0.2)
            time.sleep(1.0 if instance == 0 else 0.0)
            if instance == 1:
                restart_run.wait(120)
        finally:
            codes.append(daemon.stop())
    restart_run.wait(120)
    print(restart_run.client_lines())
    if restart_run.returncode != 0 or not os.path.exists(work("restart.json")):
        print(restart_run.output)
        check(False, "the client started before mocapd exits 0 (exit %s)"
              % restart_run.returncode)
    else:
        with open(work("restart.json")) as f:
            restart = json.load(f)
        check(restart["connections"] >= 2 and len(restart["instances"]) == 2,
              "started before mocapd, the client connects when it comes up and reconnects "
              "after its restart: %d connections, frames from %d instances"
              % (restart["connections"], len(restart["instances"])))
        check_pose(restart, "after the restart")
    check(codes == [0, 0], "both mocapd instances stopped cleanly (exits %s)" % codes)

    return exit_status()


if __name__ == "__main__":
    sys.exit(main())
