#!/usr/bin/python3
"""How much a LiDAR's intensity alone says of the class, in the simulator and on real scans.

Issue 23's question: the label-propagation ablation finds the networks better *with*
intensity on the simulated OS0-128 (docs/results.md), the paper finds them better without it
on the real one. If the simulator's remission model makes intensity a far stronger cue than a
real sensor's, a network trained there learns to lean on it, and the ranking follows.

The measure: the normalised mutual information I(C; B) / H(C) between a point's class C and
its intensity bin B, the share of the class's uncertainty that intensity alone removes (0: no
information, 1: intensity gives the class). B is one of 32 equal-count bins of the dataset's
own intensities, so a gain, an offset or a unit (0-1 remission, 0-255 reflectivity) cancels:
only the order of the values counts, as with `input.intensity: rank`. It is given over all
classes and over the ground classes alone (road, sidewalk, terrain, vegetation: flat in the
simulator's presets, so there nothing but intensity tells them apart).

The real labelled scans (SemanticKITTI) are only measured here, never trained or tuned on.

Usage: scripts/intensity_information.py [--sim-flight DIR]... [--sim-kitti ROOT SEQ]...
                                        [--real-kitti DIR]... [--every N] [--out FILE.md]
"""
import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent
sys.path.insert(0, os.environ.get("SEMFUSE_PYTHON", str(HERE / "build" / "python")))
import semfuse  # noqa: E402  (the path above first)

BINS = 32
GROUND = ("road", "sidewalk", "terrain", "vegetation")


def normalised_mi(classes, intensity, keep=None):
    """I(C; B) / H(C) in [0, 1], B the equal-count bin of each intensity (ties share a bin)."""
    if keep is not None:
        classes, intensity = classes[keep], intensity[keep]
    if classes.size == 0:
        return float("nan"), 0
    edges = np.unique(np.quantile(intensity, np.linspace(0, 1, BINS + 1)[1:-1]))
    b = np.searchsorted(edges, intensity, side="right")
    _, c = np.unique(classes, return_inverse=True)
    joint = np.zeros((c.max() + 1, b.max() + 1))
    np.add.at(joint, (c, b), 1)
    p = joint / joint.sum()
    pc, pb = p.sum(1, keepdims=True), p.sum(0, keepdims=True)
    nz = p > 0
    mi = float((p[nz] * np.log(p[nz] / (pc @ pb)[nz])).sum())
    hc = float(-(pc[pc > 0] * np.log(pc[pc > 0])).sum())
    return (mi / hc if hc > 0 else float("nan")), int(classes.size)


def measure(name, clouds, space):
    """clouds: (semfuse15 labels, intensity) per scan; unknown labels are left out."""
    labels = np.concatenate([l for l, _ in clouds]).astype(np.int64)
    intensity = np.concatenate([i for _, i in clouds]).astype(np.float64)
    known = (labels >= 0) & (labels < len(space.names)) & np.isfinite(intensity)
    labels, intensity = labels[known], intensity[known]
    ground_ids = [space.id(n) for n in GROUND]
    all_nmi, n = normalised_mi(labels, intensity)
    ground_nmi, ng = normalised_mi(labels, intensity, np.isin(labels, ground_ids))
    zero = float((intensity == 0).mean())
    return {"name": name, "points": n, "nmi": all_nmi, "ground_points": ng, "ground_nmi": ground_nmi, "zero": zero}


def sim_flight(path, every):
    seq = semfuse.Sequence.open(path)
    lidar = seq.lidars[0]["name"]
    count = len(seq.scan_stamps(lidar))
    clouds = []
    for k in range(0, count, every):
        cloud = seq.scan(k, lidar)
        if cloud.labels is not None:
            clouds.append((np.asarray(cloud.labels), np.asarray(cloud.intensity)))
    return clouds


def kitti_folder(root, encoding, space, every):
    """A SemanticKITTI-layout sequence folder: velodyne/*.bin with labels/*.label."""
    root = Path(root)
    clouds = []
    for k, bin_path in enumerate(sorted((root / "velodyne").glob("*.bin"))):
        if k % every:
            continue
        cloud = semfuse.read_kitti_bin(bin_path)
        n = np.asarray(cloud.intensity).size
        ids, _ = semfuse.read_kitti_labels(root / "labels" / (bin_path.stem + ".label"), n)
        labels = np.asarray(space.map_external(encoding, ids)) if encoding else np.asarray(ids)
        clouds.append((labels, np.asarray(cloud.intensity)))
    if not clouds:
        raise SystemExit(f"intensity_information: {root}/velodyne holds no .bin scan")
    return clouds


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-flight", action="append", default=[], help="a simulated semfuse sequence (its first LiDAR)")
    ap.add_argument("--sim-kitti", action="append", default=[], help="a simulated SemanticKITTI-layout sequence folder (semfuse labels)")
    ap.add_argument("--real-kitti", action="append", default=[], help="a real SemanticKITTI sequence folder (measured only)")
    ap.add_argument("--every", type=int, default=10, help="every n-th scan of the simulated ones")
    ap.add_argument("--out", help="write the table here too (Markdown)")
    a = ap.parse_args()
    space = semfuse.LabelSpace.semfuse15()
    rows = []
    for p in a.sim_flight:
        rows.append(measure(f"simulated OS0-128 flight {Path(p).name}", sim_flight(p, a.every), space))
    for p in a.sim_kitti:
        rows.append(measure(f"simulated HDL-64E drive {Path(p).name}", kitti_folder(p, None, space, a.every), space))
    for p in a.real_kitti:
        rows.append(measure(f"real SemanticKITTI {Path(p).name}", kitti_folder(p, "semantickitti", space, 1), space))
    if not rows:
        ap.error("give at least one of --sim-flight, --sim-kitti, --real-kitti")
    lines = ["| data | points | I(C;B)/H(C), all classes | ground points | I(C;B)/H(C), road/sidewalk/terrain/vegetation | intensity exactly 0 |",
             "|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['points']:,} | {r['nmi']:.3f} | {r['ground_points']:,} | {r['ground_nmi']:.3f} | {100 * r['zero']:.1f} % |")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if a.out:
        tmp = a.out + ".tmp"
        Path(tmp).write_text(text)
        os.replace(tmp, a.out)


if __name__ == "__main__":
    main()
