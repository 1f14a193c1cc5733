"""Two clothlab binaries side by side, in alternating rounds: the speed rule of an engine change.

    python3 benches/versus_base.py --base OLD_CLOTHLAB [--base ANOTHER] [--bin target/release/clothlab]
        [--rounds 6] [--sizes 32,64,128,256] [--threads 1,2] [--lab wind.toml ...]
        [--set sim.provot_sweeps=1 ...] [--json]

Each round runs `clothlab bench` on labs/warp_bench.toml at every size and thread count, and on
labs/pinned2.toml and labs/self_collision.toml at their own size (or on the `--lab`s given, at
their own size), with every `--set` applied, with both binaries, in an
order that alternates between rounds (so neither always runs first after a pause). Prints per
case both binaries' median steps/s and the median (min–max) over rounds of each round's
new / base ratio: the figure the "within 5 %" rule reads. No Warp needed (versus_warp.py adds
it). On a shared VM judge the per-round ratios, not the absolute rates.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def bench(binary, lab, sizes, threads, sets):
    cmd = [binary, "bench", os.path.join(ROOT, "labs", lab), "--threads", threads,
           "--repeats", "3", "--json"]
    if sizes:
        cmd += ["--sizes", sizes]
    for s in sets:
        cmd += ["--set", s]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return {(lab, r["size"], r["threads"]): r["steps_per_s"] for r in json.loads(out)}


def spread(values):
    return statistics.median(values), min(values), max(values)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "clothlab"))
    ap.add_argument("--base", required=True, action="append",
                    help="the clothlab binary before the change (repeat for several)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--sizes", default="32,64,128,256")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--lab", action="append", default=[],
                    help="a lab under labs/ to time at its own size instead of the default three")
    ap.add_argument("--set", action="append", default=[], help="FIELD=VALUE for every lab timed")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    cases = [(lab, None) for lab in args.lab] or [
        ("warp_bench.toml", args.sizes), ("pinned2.toml", None), ("self_collision.toml", None)]
    binaries = [args.bin] + args.base
    runs = {b: {} for b in binaries}
    for r in range(args.rounds):
        order = binaries if r % 2 == 0 else binaries[::-1]
        for lab, sizes in cases:
            for binary in order:
                for key, rate in bench(binary, lab, sizes, args.threads, args.set).items():
                    runs[binary].setdefault(key, []).append(rate)
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr, flush=True)

    rows = []
    for key, new in runs[args.bin].items():
        row = {"lab": key[0], "size": key[1], "threads": key[2],
               "steps_per_s": statistics.median(new), "bases": []}
        for base in args.base:
            b = runs[base][key]
            row["bases"].append({"bin": base, "steps_per_s": statistics.median(b),
                                 "new_over_base": spread([x / y for x, y in zip(new, b)])})
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    head = "| lab | N² | threads | new steps/s |"
    line = "|---|---:|---:|---:|"
    for i, base in enumerate(args.base):
        head += f" base {i + 1} steps/s | new / base {i + 1}, median (min–max) |"
        line += "---:|---|"
    print("\n".join(f"base {i + 1}: {b}" for i, b in enumerate(args.base)))
    print(head)
    print(line)
    for row in rows:
        cells = [row["lab"], str(row["size"]), str(row["threads"]), f"{row['steps_per_s']:,.0f}"]
        for b in row["bases"]:
            s = b["new_over_base"]
            cells += [f"{b['steps_per_s']:,.0f}", f"{s[0]:.3f} ({s[1]:.3f}–{s[2]:.3f})"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
