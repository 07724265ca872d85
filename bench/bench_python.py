#!/usr/bin/python3
"""The Python module's overhead: one scan loaded, fused with the camera images, de-skewed
into W and integrated into a map, from Python (four calls of the module) and from C++
(semfuse._bench.fuse_and_integrate_seconds: the same four calls inside C++). The two are
interleaved scan by scan, each with its own map, so that both see the same machine load and
the same map growth; prints the medians and their ratio.

    PYTHONPATH=build/python /usr/bin/python3 bench/bench_python.py SEQUENCE [--scans N] [--rounds R]
"""
import argparse
import statistics
import time

import semfuse


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sequence")
    ap.add_argument("--scans", type=int, default=20, help="scans per round (from the first)")
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    space = semfuse.LabelSpace.semfuse15()
    seq = semfuse.Sequence.open(a.sequence)
    fusion = semfuse.ScanFusion(seq, space)
    scans = min(a.scans, fusion.num_scans)
    py_s, cpp_s = [], []
    for r in range(a.rounds):
        map_py, map_cpp = semfuse.SemanticMap(classes=len(space)), semfuse.SemanticMap(classes=len(space))
        for i in range(scans):
            # Alternate which goes first, so that neither always finds the other's file reads cached.
            order = (0, 1) if (i + r) % 2 == 0 else (1, 0)
            for which in order:
                if which == 0:
                    t0 = time.perf_counter()
                    fused = fusion.fuse(fusion.load(i))
                    map_py.integrate(fusion.deskew(fused.cloud))
                    py_s.append(time.perf_counter() - t0)
                else:
                    cpp_s.append(semfuse._bench.fuse_and_integrate_seconds(fusion, map_cpp, i))
        assert len(map_py) == len(map_cpp)
    py, cpp = statistics.median(py_s), statistics.median(cpp_s)
    print(f"{seq.name}: {scans} scans x {a.rounds} rounds, load + fuse + de-skew + integrate of one scan")
    print(f"  C++    median {cpp * 1e3:8.2f} ms")
    print(f"  Python median {py * 1e3:8.2f} ms")
    print(f"  Python / C++  {py / cpp:8.3f}  ({(py / cpp - 1) * 100:+.1f} %)")


if __name__ == "__main__":
    main()
