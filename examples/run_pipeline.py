#!/usr/bin/python3
"""Run the online pipeline over a sequence (or a bag) as `semfuse run` does, then write its 3D view.

    PYTHONPATH=build/python /usr/bin/python3 examples/run_pipeline.py SEQUENCE OUT
"""
import sys

import semfuse

sequence, out = sys.argv[1], sys.argv[2]
metrics = semfuse.run(sequence=sequence, out=out, playback="fast",
                      progress=lambda done, total, phase: print(f"\r{phase} {done}/{total}", end="", flush=True))
print()
timing = metrics["timing"]
print(f"map: {metrics['map']['voxels']} voxels; clouds {timing['cloud_hz']:.1f} Hz at {timing['cpu_load'] * 100:.0f} % CPU")
for r in metrics["results"]:
    print(f"  {r['name']} ({r['iou_kind']}): mIoU {r['miou'] * 100:.1f} %")
semfuse.write_view(out, out + "/view")
print("3D view:", out + "/view/index.html")
