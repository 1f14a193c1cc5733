"""Times NVIDIA Warp's cloth benchmark on the CPU, for `docs/speed.md`'s side-by-side table.

The cloth class and kernels come from the installed wheel (warp-lang 1.19.0,
warp/examples/benchmarks/); `benchmark_cloth.py` imports pxr and runs its whole benchmark at import,
so only its `Cloth` class is taken out of the file and executed here.

    python3 benches/warp_cloth.py [--sizes 32,64,128,256] [--frames 20] [--repeats 5] [--json]

Prints, per size, the median over repeats of steps/s (one step = one of the 16 substeps of a
60 fps frame, dt = 1/960 s), with the steps timed after a warm-up frame (kernels compile on first
use). Warp's CPU backend runs kernels on one thread.
"""

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import warp as wp

BENCH_DIR = os.path.join(os.path.dirname(wp.__file__), "examples", "benchmarks")


def load_cloth_class():
    src = open(os.path.join(BENCH_DIR, "benchmark_cloth.py")).read()
    start = src.index("class Cloth:")
    end = src.index("def run_benchmark")
    scope = {"np": np}
    exec(src[start:end], scope)
    return scope["Cloth"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="32,64,128,256")
    ap.add_argument("--frames", type=int, default=0, help="frames per repeat (0: about 0.5 s each)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    wp.config.quiet = True
    wp.init()
    wp.set_device("cpu")
    sys.path.insert(0, BENCH_DIR)
    import benchmark_cloth_warp  # only kernels and the integrator class, no side effects

    Cloth = load_cloth_class()
    substeps, dt = 16, 1.0 / 60.0
    rows = []
    for n in [int(s) for s in args.sizes.split(",")]:
        cloth = Cloth(
            lower=(0.0, 0.0, 0.0), dx=n, dy=n, radius=0.1, stretch_stiffness=1000.0,
            bend_stiffness=1000.0, shear_stiffness=1000.0, mass=0.1, fix_corners=True,
        )
        integ = benchmark_cloth_warp.WpIntegrator(cloth, "cpu")
        integ.simulate(dt, substeps)  # warm-up: compiles and loads the kernels
        frames = args.frames
        if frames <= 0:
            t = time.perf_counter()
            integ.simulate(dt, substeps)
            frames = max(2, int(0.5 / max(time.perf_counter() - t, 1e-6)))
        rates = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            for _ in range(frames):
                integ.simulate(dt, substeps)
            rates.append(frames * substeps / (time.perf_counter() - t))
        row = {
            "peer": "warp-cpu", "size": n, "threads": 1, "springs": cloth.num_springs,
            "steps_per_s": statistics.median(rates),
            "ns_per_spring_step": 1e9 / statistics.median(rates) / cloth.num_springs,
            "repeats": [round(r, 1) for r in rates],
        }
        rows.append(row)
        if not args.json:
            print(f"warp-cpu {n:4}²  {row['steps_per_s']:10.1f} steps/s  "
                  f"{row['ns_per_spring_step']:6.2f} ns/spring-step  ({cloth.num_springs} springs)",
                  flush=True)
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
