#!/usr/bin/python3
"""Builds the add-on's zip for Blender's Preferences > Add-ons > Install:

    python3 service/clients/blender/package.py [--out mocap_blender.zip]

The zip holds one folder, mocap_blender/: this folder's add-on files, the Python subscriber
(service/clients/python/mocap_subscriber.py) and mocap_pb2.py compiled from proto/mocap.proto
with protoc, so the installed add-on needs neither the repository nor protoc.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
FILES = ["__init__.py", "mocap_link.py", "record.py", "README.md"]
SUBSCRIBER = os.path.join(ROOT, "service", "clients", "python", "mocap_subscriber.py")
PROTO_DIR = os.path.join(ROOT, "proto")


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="mocap_blender.zip")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["protoc", "--python_out=" + tmp, "-I", PROTO_DIR,
                        os.path.join(PROTO_DIR, "mocap.proto")], check=True)
        with zipfile.ZipFile(args.out, "w", zipfile.ZIP_DEFLATED) as z:
            for name in FILES:
                z.write(os.path.join(HERE, name), "mocap_blender/" + name)
            z.write(SUBSCRIBER, "mocap_blender/mocap_subscriber.py")
            z.write(os.path.join(tmp, "mocap_pb2.py"), "mocap_blender/mocap_pb2.py")
    print("%s: mocap_blender/ (%s, mocap_subscriber.py, mocap_pb2.py)" % (args.out, ", ".join(FILES)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
