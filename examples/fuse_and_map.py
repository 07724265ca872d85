#!/usr/bin/python3
"""Fuse every scan of a sequence with its camera images and map it; print the map's classes.

    PYTHONPATH=build/python /usr/bin/python3 examples/fuse_and_map.py SEQUENCE [OUT.sfmap]
"""
import sys

import numpy as np
import semfuse

space = semfuse.LabelSpace.semfuse15()
seq = semfuse.Sequence.open(sys.argv[1])
fusion = semfuse.ScanFusion(seq, space)  # the simulator's perception; lidar_model="..." for the network
m = semfuse.SemanticMap(voxel_size=0.25, horizon=10, classes=len(space))
for i in range(fusion.num_scans):
    fused = fusion.fuse(fusion.load(i))      # Eq. 1-5: the LiDAR network's and the cameras' evidence
    m.integrate(fusion.deskew(fused.cloud))  # Eq. 8: the voxels' log-space Bayes update
labels = m.voxels()["labels"]
print(f"{seq.name}: {len(m)} voxels")
for c in np.argsort(-np.bincount(labels, minlength=len(space)))[:5]:
    print(f"  {space.name_of(int(c)):<12} {np.mean(labels == c) * 100:5.1f} %")
if len(sys.argv) > 2:
    m.save_compact(sys.argv[2])
    print("saved", sys.argv[2])
