#!/usr/bin/env python3
"""Writes the calibration fixtures of tests/capture/calibration_test.cc.

One 4-camera rig (Z up, metres, as Pose2Sim worlds are) in three published formats:
  pose2sim_calib.toml        Pose2Sim Calib.toml, as Pose2Sim's toml_write() lays it out
  easymocap/intri.yml, extri.yml   EasyMocap's OpenCV FileStorage files
  opencv_sample_cam_02.yml   OpenCV's calibration sample output (camera cam_02 alone)
and an 11-camera anipose calibration.toml (translations in mm, cam_0 .. cam_10, names A..K),
where a lexical sort of the table keys would put cam_10 before cam_2.
Plain Python (no numpy); rerun with: python3 make_fixtures.py
"""
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def normalize(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def matvec(R, v):
    return [sum(R[i][j] * v[j] for j in range(3)) for i in range(3)]


def look_at(position, target, up):
    z = normalize([t - p for t, p in zip(target, position)])
    x = normalize(cross(z, up))
    y = cross(z, x)
    return [x, y, z]  # rows: cam_from_world


def rodrigues(R):
    angle = math.acos(max(-1.0, min(1.0, (R[0][0] + R[1][1] + R[2][2] - 1) / 2)))
    axis = [R[2][1] - R[1][2], R[0][2] - R[2][0], R[1][0] - R[0][1]]
    s = 2 * math.sin(angle)
    return [a / s * angle for a in axis]


def matrix_from_rodrigues(r):
    angle = math.sqrt(sum(x * x for x in r))
    k = [x / angle for x in r]
    c, s = math.cos(angle), math.sin(angle)
    K = [[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]
    KK = [[sum(K[i][m] * K[m][j] for m in range(3)) for j in range(3)] for i in range(3)]
    return [[(1 if i == j else 0) + s * K[i][j] + (1 - c) * KK[i][j] for j in range(3)] for i in range(3)]


def check_rodrigues(R):
    back = matrix_from_rodrigues(rodrigues(R))
    assert max(abs(back[i][j] - R[i][j]) for i in range(3) for j in range(3)) < 1e-12


def ring(n, radius, height, target, up, first_deg=20.0):
    cams = []
    for i in range(n):
        a = math.radians(first_deg + 360.0 * i / n + 7.0 * (i % 3))
        radius_i = radius * (1.0 + 0.04 * ((i * 7) % 5 - 2))
        height_i = height * (1.0 + 0.05 * ((i * 3) % 4 - 1.5))
        if up[2] == 1:
            pos = [radius_i * math.cos(a), radius_i * math.sin(a), height_i]
        else:
            pos = [radius_i * math.cos(a), height_i, radius_i * math.sin(a)]
        R = look_at(pos, target, up)
        t = [-x for x in matvec(R, pos)]
        check_rodrigues(R)
        cams.append((R, t))
    return cams


def f(x, digits=12):
    return repr(round(x, digits) + 0.0)  # + 0.0: no "-0.0"


# The 4-camera rig (Pose2Sim, EasyMocap, OpenCV sample).
intrinsics = [  # fx, fy, cx, cy, k1, k2, p1, p2
    (1137.25, 1139.5, 958.125, 541.25, -0.047, 0.0121, 0.00031, -0.00052),
    (1142.0, 1141.5, 961.5, 538.75, -0.051, 0.0134, -0.00022, 0.00041),
    (1128.75, 1130.25, 955.0, 544.5, -0.043, 0.0098, 0.00018, 0.00027),
    (1150.5, 1149.0, 963.25, 536.0, -0.055, 0.0142, -0.00035, -0.00019),
]
rig = ring(4, 3.6, 1.7, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])
names = ["cam_01", "cam_02", "cam_03", "cam_04"]

with open(os.path.join(HERE, "pose2sim_calib.toml"), "w") as out:
    for name, (fx, fy, cx, cy, k1, k2, p1, p2), (R, t) in zip(names, intrinsics, rig):
        r = rodrigues(R)
        out.write(f"[{name}]\n")
        out.write(f'name = "{name}"\n')
        out.write("size = [ 1920.0, 1080.0]\n")
        out.write(f"matrix = [ [ {fx}, 0.0, {cx}], [ 0.0, {fy}, {cy}], [ 0.0, 0.0, 1.0]]\n")
        out.write(f"distortions = [ {k1}, {k2}, {p1}, {p2}]\n")
        out.write(f"rotation = [ {f(r[0])}, {f(r[1])}, {f(r[2])}]\n")
        out.write(f"translation = [ {f(t[0])}, {f(t[1])}, {f(t[2])}]\n")
        out.write("fisheye = false\n\n")
    out.write("[metadata]\nadjusted = false\nerror = 0.0\n")


def opencv_matrix(key, rows, cols, values):
    data = ", ".join(f(v) for v in values)
    return f"{key}: !!opencv-matrix\n  rows: {rows}\n  cols: {cols}\n  dt: d\n  data: [{data}]\n"


os.makedirs(os.path.join(HERE, "easymocap"), exist_ok=True)
with open(os.path.join(HERE, "easymocap", "intri.yml"), "w") as out:
    out.write("%YAML:1.0\n---\nnames:\n")
    for name in names:
        out.write(f'  - "{name}"\n')
    for name, (fx, fy, cx, cy, k1, k2, p1, p2) in zip(names, intrinsics):
        out.write(opencv_matrix(f"K_{name}", 3, 3, [fx, 0, cx, 0, fy, cy, 0, 0, 1]))
        out.write(f"H_{name}: 1080\nW_{name}: 1920\n")
        out.write(opencv_matrix(f"dist_{name}", 1, 5, [k1, k2, p1, p2, 0.0]))
with open(os.path.join(HERE, "easymocap", "extri.yml"), "w") as out:
    out.write("%YAML:1.0\n---\nnames:\n")
    for name in names:
        out.write(f'  - "{name}"\n')
    for name, (R, t) in zip(names, rig):
        out.write(opencv_matrix(f"R_{name}", 3, 1, rodrigues(R)))
        out.write(opencv_matrix(f"Rot_{name}", 3, 3, [x for row in R for x in row]))
        out.write(opencv_matrix(f"T_{name}", 3, 1, t))

fx, fy, cx, cy, k1, k2, p1, p2 = intrinsics[1]
with open(os.path.join(HERE, "opencv_sample_cam_02.yml"), "w") as out:
    out.write('%YAML:1.0\n---\ncalibration_time: "Sat Dec 13 20:47:00 2025"\n')
    out.write("nr_of_frames: 25\nimage_width: 1920\nimage_height: 1080\nboard_width: 9\n")
    out.write("board_height: 6\nsquare_size: 25.\nfix_aspect_ratio: 1.\nflags: 2\nfisheye_model: 0\n")
    out.write("camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n")
    out.write(f"   data: [ {fx}, 0., {cx}, 0., {fy}, {cy}, 0., 0., 1. ]\n")
    out.write("distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n")
    out.write(f"   data: [ {k1}, {k2}, {p1}, {p2}, 0. ]\n")
    out.write("avg_reprojection_error: 2.8731e-01\n")

# The 11-camera anipose file: Y up, board units in mm, names A..K.
ani = ring(11, 4200.0, 1900.0, [0.0, 1000.0, 0.0], [0.0, 1.0, 0.0], first_deg=0.0)
with open(os.path.join(HERE, "anipose_calibration.toml"), "w") as out:
    for i, (R, t) in enumerate(ani):
        r = rodrigues(R)
        focal = 1170.0 + 3.5 * i
        out.write(f"[cam_{i}]\n")
        out.write(f'name = "{chr(ord("A") + i)}"\n')
        out.write("size = [ 1920, 1080,]\n")
        out.write(f"matrix = [ [ {focal}, 0.0, 959.5,], [ 0.0, {focal}, 539.5,], [ 0.0, 0.0, 1.0,],]\n")
        out.write(f"distortions = [ {-0.06 + 0.004 * i}, 0.0, 0.0, 0.0, 0.0,]\n")
        out.write(f"rotation = [ {f(r[0])}, {f(r[1])}, {f(r[2])},]\n")
        out.write(f"translation = [ {f(t[0], 9)}, {f(t[1], 9)}, {f(t[2], 9)},]\n\n")
    out.write("[metadata]\nadjusted = false\nerror = 0.2134\n")
