"""How self-collision's cost grows with the cloth: N^α over 32² to 256² points (issue 6: α ≤ 1.1).

    python3 benches/self_collision_scaling.py [--bin target/release/clothlab] [--steps 20]
        [--sizes 32,64,128,256] [--threads 1]

Times `clothlab bench labs/self_collision.toml` at each size (the lab's spacing kept, so the
cloth grows with N) and fits log(hash + self-collide µs a step) against log(points) by least
squares. The first steps of the lab are a free fall onto the plane, the same work per point at
every size; more steps take in the landing, where the pile's contacts differ between sizes.
"""

import argparse
import json
import math
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "clothlab"))
    ap.add_argument("--steps", default="20")
    ap.add_argument("--sizes", default="32,64,128,256")
    ap.add_argument("--threads", default="1")
    args = ap.parse_args()
    out = subprocess.run(
        [args.bin, "bench", os.path.join(ROOT, "labs", "self_collision.toml"), "--sizes",
         args.sizes, "--threads", args.threads, "--steps", args.steps, "--repeats", "3", "--json"],
        capture_output=True, text=True, check=True,
    ).stdout
    xs, ys = [], []
    for row in json.loads(out):
        stage = row["stage_us_per_step"]
        t = stage["hash"] + stage["self_collide"]
        print(f"{row['size']:4}²  hash {stage['hash']:9.1f}  self-collide {stage['self_collide']:9.1f}"
              f"  µs a step")
        xs.append(math.log(row["points"]))
        ys.append(math.log(t))
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    alpha = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    print(f"alpha = {alpha:.3f}")


if __name__ == "__main__":
    main()
