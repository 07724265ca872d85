#!/usr/bin/python3
"""Read real scans: a SemanticKITTI scan with its labels, and an Ouster packet capture.

    PYTHONPATH=build/python /usr/bin/python3 examples/real_scans.py ../shared/data
"""
import pathlib
import sys

import numpy as np
import semfuse

data = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data")
space = semfuse.LabelSpace.semfuse15()

kitti = data / "semantickitti_seq01"
cloud = semfuse.read_kitti_bin(kitti / "velodyne" / "000000.bin")
semantic, _ = semfuse.read_kitti_labels(kitti / "labels" / "000000.label", len(cloud))
cloud.labels = space.map_external("semantickitti", semantic)
counts = np.bincount(cloud.labels[cloud.labels != 255], minlength=len(space))
print(f"SemanticKITTI: {len(cloud)} points, most common {space.name_of(int(counts.argmax()))}")

pcap = next((data / "ouster_more").glob("*.pcap"))
frames = semfuse.read_ouster_pcap(pcap, pcap.with_suffix(".json"))
ranges = np.linalg.norm(frames[0].positions, axis=1)
print(f"{pcap.name}: {len(frames)} frames, the first {len(frames[0])} points, median range {np.median(ranges):.1f} m")
