"""clothlab against NVIDIA Warp's CPU cloth benchmark, side by side: the table of docs/speed.md.

    python3 benches/versus_warp.py [--warp-python PY] [--bin target/release/clothlab]
        [--base OTHER_CLOTHLAB] [--rounds 6] [--sizes 32,64,128,256] [--threads 1,2] [--json]

Each round runs Warp (`benches/warp_cloth.py` under PY, the Python that has warp-lang 1.19.0)
and `clothlab bench labs/warp_bench.toml` at every size and thread count, and `--base`'s binary
beside it if given, in an order that alternates between rounds, so every ratio compares runs
minutes apart on the same host. Prints per size Warp's median steps/s, clothlab's median
steps/s and ns per spring-step per thread count, and the median (min–max) over rounds of each
round's clothlab / Warp ratio; with `--base`, the median of the per-round new / base ratios too.
On a shared VM a host's noisy spell moves both programs, so judge ratios, not absolute rates.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def warp_round(python, sizes):
    out = subprocess.run(
        [python, os.path.join(HERE, "warp_cloth.py"), "--sizes", sizes, "--repeats", "3", "--json"],
        capture_output=True, text=True, check=True,
    ).stdout
    # Warp prints its start-up banner on stdout, whatever `wp.config.quiet` says; the JSON is
    # the last line
    return {row["size"]: row["steps_per_s"] for row in json.loads(out.strip().splitlines()[-1])}


def clothlab_round(binary, sizes, threads):
    out = subprocess.run(
        [binary, "bench", os.path.join(ROOT, "labs", "warp_bench.toml"), "--sizes", sizes,
         "--threads", threads, "--repeats", "3", "--json"],
        capture_output=True, text=True, check=True,
    ).stdout
    return {(r["size"], r["threads"]): (r["steps_per_s"], r["ns_per_spring_step"])
            for r in json.loads(out)}


def spread(values):
    return statistics.median(values), min(values), max(values)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--warp-python", default=sys.executable,
                    help="a Python with warp-lang 1.19.0 installed (default: this one)")
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "clothlab"))
    ap.add_argument("--base", help="a second clothlab binary to time beside --bin")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--sizes", default="32,64,128,256")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    sizes = [int(s) for s in args.sizes.split(",")]
    threads = [int(t) for t in args.threads.split(",")]
    binaries = [args.bin] + ([args.base] if args.base else [])
    warp = {n: [] for n in sizes}
    runs = {b: {(n, t): [] for n in sizes for t in threads} for b in binaries}
    for r in range(args.rounds):
        jobs = ["warp"] + binaries
        # alternate the order so no program always runs first after a pause
        for job in (jobs if r % 2 == 0 else jobs[::-1]):
            if job == "warp":
                for n, rate in warp_round(args.warp_python, args.sizes).items():
                    warp[n].append(rate)
            else:
                for key, value in clothlab_round(job, args.sizes, args.threads).items():
                    runs[job][key].append(value)
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr, flush=True)

    rows = []
    for n in sizes:
        for t in threads:
            new = runs[args.bin][(n, t)]
            ratios = [c[0] / w for c, w in zip(new, warp[n])]
            row = {
                "size": n, "threads": t,
                "warp_steps_per_s": statistics.median(warp[n]),
                "steps_per_s": statistics.median(c[0] for c in new),
                "ns_per_spring_step": statistics.median(c[1] for c in new),
                "times_warp": spread(ratios),
            }
            if args.base:
                base = runs[args.base][(n, t)]
                row["base_times_warp"] = spread([c[0] / w for c, w in zip(base, warp[n])])
                row["new_over_base"] = spread([a[0] / b[0] for a, b in zip(new, base)])
            rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
        return

    cols = "| N² | Warp steps/s | threads | clothlab steps/s | ns/spring-step | × Warp, median (min–max) |"
    line = "|---:|---:|---:|---:|---:|---|"
    if args.base:
        cols += " base × Warp | new / base |"
        line += "---|---|"
    print(cols)
    print(line)
    fmt = lambda s: f"{s[0]:.2f} ({s[1]:.2f}–{s[2]:.2f})"
    for row in rows:
        cells = [f"{row['size']}", f"{row['warp_steps_per_s']:,.0f}", f"{row['threads']}",
                 f"{row['steps_per_s']:,.0f}", f"{row['ns_per_spring_step']:.2f}",
                 fmt(row["times_warp"])]
        if args.base:
            cells += [fmt(row["base_times_warp"]), fmt(row["new_over_base"])]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
