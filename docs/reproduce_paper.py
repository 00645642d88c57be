#!/usr/bin/python3
"""Reproduces the paper's experiment (Akita et al., Fig. 4 and Fig. 5) with `mocap train`.

Trains the denoiser with the derivative loss and with plain MSE, several seeds each, plots
the mean validation angle MSE per epoch with its spread (Fig. 4), reports the integral over
the early epochs, and plots the per-frame error of one joint before and after denoising on a
motion of the test split (Fig. 5). Needs Debian's python3-matplotlib.

  docs/reproduce_paper.py --data /path/to/bandai-namco/bvh

Runs that already finished (their CSV has every epoch) are not trained again.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def run(cmd):
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def read_bvh_angles(path, channel_names):
    """Frames x channels of a BVH file, plus the column of every (joint, channel) asked for."""
    with open(path) as f:
        lines = f.read().split("\n")
    columns, joint, index = {}, None, 0
    i = 0
    while not lines[i].strip().startswith("MOTION"):
        words = lines[i].split()
        if words and words[0] in ("ROOT", "JOINT"):
            joint = words[1]
        elif words and words[0] == "CHANNELS":
            for name in words[2:]:
                columns[(joint, name)] = index
                index += 1
        i += 1
    frames = [list(map(float, l.split())) for l in lines[i + 3:] if l.strip()]
    return frames, [columns[c] for c in channel_names]


def all_rotation_channels(path):
    """(joint, channel) of every rotation channel below the BVH root."""
    names, joint, root = [], None, None
    with open(path) as f:
        for line in f:
            words = line.split()
            if not words:
                continue
            if words[0] == "MOTION":
                break
            if words[0] in ("ROOT", "JOINT"):
                joint = words[1]
                root = root or joint
            elif words[0] == "CHANNELS" and joint != root:
                names += [(joint, c) for c in words[2:] if c.endswith("rotation")]
    return names


def wrap(d):
    return (d + 180.0) % 360.0 - 180.0


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="folder of the BVH files (train/dev/test split by file name)")
    p.add_argument("--mocap", default=os.path.join(root, "build", "service", "mocap"))
    p.add_argument("--runs", default=os.path.join(root, "runs", "paper"), help="where models and logs go")
    p.add_argument("--docs", default=os.path.join(here, "figures"), help="where the PNGs and the numbers go")
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--samples-per-epoch", type=int, default=20000)
    p.add_argument("--early-epochs", type=int, default=5, help="the integral runs over epochs 1..N")
    p.add_argument("--representation", default="euler-unwrapped")
    p.add_argument("--input", default="relative", help="network input: relative or absolute (see docs/denoiser.md)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--val-windows", type=int, default=2048)
    p.add_argument("--motion", default="dataset-1_walk_chimpira_001.bvh", help="test-split motion of Fig. 5")
    p.add_argument("--donor", default="dataset-1_run_angry_001.bvh", help="test-split motion the spikes borrow from")
    p.add_argument("--joint", default="auto", help="joint of Fig. 5 (auto: the angle the largest spike hits)")
    p.add_argument("--channel", default="Zrotation")
    p.add_argument("--lookahead", type=int, default=8)
    args = p.parse_args()

    os.makedirs(args.runs, exist_ok=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    losses = ["deriv", "mse"]
    curves = {}
    for loss in losses:
        for seed in seeds:
            out = os.path.join(args.runs, f"{loss}_seed{seed}.pt")
            log = out + ".csv"
            if not (os.path.exists(log) and len(read_csv(log)) >= args.epochs and os.path.exists(out)):
                for stale in (log, out + ".ckpt"):
                    if os.path.exists(stale):
                        os.remove(stale)
                run([args.mocap, "train", "--data", args.data, "--out", out, "--loss", loss, "--seed", str(seed),
                     "--epochs", str(args.epochs), "--samples-per-epoch", str(args.samples_per_epoch),
                     "--representation", args.representation, "--input", args.input,
                     "--threads", str(args.threads),
                     "--val-windows", str(args.val_windows),
                     "--data-license", "CC BY-NC 4.0 (Bandai Namco Research Motion Dataset, arXiv 2306.08861)"])
            rows = read_csv(log)[: args.epochs]
            curves[(loss, seed)] = [float(r["val_angle_mse"]) for r in rows]
            curves.setdefault(("throughput", loss), []).append(
                sum(float(r["samples_per_s"]) for r in rows) / len(rows))

    # Fig. 4: mean validation angle MSE per epoch, spread = min..max over seeds.
    epochs = list(range(1, args.epochs + 1))
    plt.figure(figsize=(6.4, 4.2))
    summary = {"epochs": args.epochs, "samples_per_epoch": args.samples_per_epoch, "seeds": seeds,
               "representation": args.representation, "input": args.input, "early_epochs": args.early_epochs,
               "losses": {}}
    for loss, color in zip(losses, ["tab:red", "tab:blue"]):
        per_seed = [curves[(loss, s)] for s in seeds]
        mean = [sum(c[e] for c in per_seed) / len(per_seed) for e in range(args.epochs)]
        lo = [min(c[e] for c in per_seed) for e in range(args.epochs)]
        hi = [max(c[e] for c in per_seed) for e in range(args.epochs)]
        label = "derivative loss" if loss == "deriv" else "MSE"
        plt.plot(epochs, mean, color=color, label=label)
        plt.fill_between(epochs, lo, hi, color=color, alpha=0.2)
        n = args.early_epochs
        # Trapezoid over epochs 1..n of the mean curve (deg^2 x epochs).
        integral = sum((mean[e] + mean[e + 1]) / 2 for e in range(n - 1))
        per_seed_integral = [sum((c[e] + c[e + 1]) / 2 for e in range(n - 1)) for c in per_seed]
        summary["losses"][loss] = {"mean_val_angle_mse": mean, "min": lo, "max": hi, "early_integral": integral,
                                   "early_integral_per_seed": per_seed_integral,
                                   "final_val_angle_rmse_deg": math.sqrt(mean[-1]),
                                   "train_samples_per_s": sum(curves[("throughput", loss)]) / len(seeds)}
    d, m = summary["losses"]["deriv"]["early_integral"], summary["losses"]["mse"]["early_integral"]
    summary["early_integral_change_percent"] = 100.0 * (d - m) / m
    plt.xlabel("epoch")
    plt.ylabel("validation angle MSE (deg$^2$)")
    plt.yscale("log")
    plt.title(f"validation error, {len(seeds)} seeds (band: min-max)")
    plt.legend()
    plt.grid(alpha=0.3)
    plt.tight_layout()
    fig4 = os.path.join(args.docs, "fig4_validation.png")
    plt.savefig(fig4, dpi=110)
    plt.close()

    # Fig. 5: per-frame error of one joint angle, noisy vs denoised, on a test-split motion.
    motion = os.path.join(args.data, args.motion)
    donor = os.path.join(args.data, args.donor)
    noisy = os.path.join(args.runs, "fig5_noisy.bvh")
    outputs = {}
    for loss in losses:
        out = os.path.join(args.runs, f"fig5_{loss}.bvh")
        run([args.mocap, "denoise", motion, out, "--model", os.path.join(args.runs, f"{loss}_seed{seeds[0]}.pt"),
             "--lookahead", str(args.lookahead), "--add-noise", "paper", "--spike-donor", donor, "--seed", "5",
             "--noisy-out", noisy])
        outputs[loss] = out
    if args.joint == "auto":
        # The rotation channel (below the root) with the largest noisy error: a spike.
        names = all_rotation_channels(motion)
        clean_all, cols = read_bvh_angles(motion, names)
        noisy_all = read_bvh_angles(noisy, names)[0]
        worst = max(range(len(names)), key=lambda k: max(
            abs(wrap(noisy_all[t][cols[k]] - clean_all[t][cols[k]])) for t in range(len(clean_all))))
        args.joint, args.channel = names[worst]
    channel = [(args.joint, args.channel)]
    clean, (col,) = read_bvh_angles(motion, channel)
    series = {"noisy": read_bvh_angles(noisy, channel)[0]}
    for loss, path in outputs.items():
        series[loss] = read_bvh_angles(path, channel)[0]
    plt.figure(figsize=(7.5, 4.2))
    styles = {"noisy": ("0.6", "noisy input"), "mse": ("tab:blue", "denoised, MSE"),
              "deriv": ("tab:red", "denoised, derivative loss")}
    fig5_numbers = {}
    for name in ["noisy", "mse", "deriv"]:
        err = [abs(wrap(series[name][t][col] - clean[t][col])) for t in range(len(clean))]
        color, label = styles[name]
        plt.plot(err, color=color, label=label, linewidth=1.2 if name != "noisy" else 1.0)
        fig5_numbers[name] = math.sqrt(sum(e * e for e in err) / len(err))
    plt.xlabel("frame (30 fps)")
    plt.ylabel(f"|error| of {args.joint} {args.channel} (deg)")
    plt.title(f"{args.motion} (test split), paper noise, lookahead {args.lookahead}")
    plt.legend()
    plt.grid(alpha=0.3)
    plt.tight_layout()
    fig5 = os.path.join(args.docs, "fig5_joint_error.png")
    plt.savefig(fig5, dpi=110)
    plt.close()
    summary["fig5"] = {"motion": args.motion, "donor": args.donor, "joint": args.joint, "channel": args.channel,
                       "lookahead": args.lookahead, "rmse_deg": fig5_numbers}

    with open(os.path.join(args.docs, "paper_reproduction.json"), "w") as f:
        json.dump(summary, f, indent=2)
    for loss in losses:
        s = summary["losses"][loss]
        print(f"{loss:6s} early integral (epochs 1-{args.early_epochs}) {s['early_integral']:.2f} deg^2*epoch, "
              f"final val RMSE {s['final_val_angle_rmse_deg']:.3f} deg, {s['train_samples_per_s']:.0f} samples/s")
    print(f"derivative loss vs MSE, early integral: {summary['early_integral_change_percent']:+.2f} %")
    print(f"Fig. 5 RMSE of {args.joint} {args.channel}: " + ", ".join(f"{k} {v:.2f}" for k, v in fig5_numbers.items()))
    print(f"wrote {fig4}, {fig5}, {os.path.join(args.docs, 'paper_reproduction.json')}")


if __name__ == "__main__":
    sys.exit(main())
