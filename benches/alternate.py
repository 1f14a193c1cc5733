#!/usr/bin/env python3
"""Two clothlab binaries timed in turn on one lab: `clothlab bench --json` with each, alternating
for --rounds rounds, so a busy or drifting host slows both alike. Prints each round's steps/s per
thread count and the median of the per-round ratios new / old.

    benches/alternate.py --new target/release/clothlab --old /tmp/clothlab-before \
        labs/wind.toml [--rounds 5] [--threads 1,2] [--set sim.provot_sweeps=1 ...]
"""
import argparse, json, statistics, subprocess, sys


def bench(binary, lab, threads, sets):
    cmd = [binary, "bench", lab, "--threads", threads, "--json"]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit {r.returncode}\n{r.stderr}")
    return {row["threads"]: row["steps_per_s"] for row in json.loads(r.stdout)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--new", required=True)
    ap.add_argument("--old", required=True)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("lab")
    a = ap.parse_args()
    ratios, seen = {}, {}
    for r in range(a.rounds):
        # alternate which binary goes first, so neither always meets a warmer or cooler host
        order = [("old", a.old), ("new", a.new)] if r % 2 == 0 else [("new", a.new), ("old", a.old)]
        got = {name: bench(binary, a.lab, a.threads, a.set) for name, binary in order}
        for t in got["new"]:
            ratios.setdefault(t, []).append(got["new"][t] / got["old"][t])
            seen.setdefault(t, []).append((got["old"][t], got["new"][t]))
            print(f"round {r + 1} threads {t}: old {got['old'][t]:,.0f}  new {got['new'][t]:,.0f} "
                  f"steps/s  ({got['new'][t] / got['old'][t]:.3f})", flush=True)
    for t in sorted(ratios):
        old = statistics.median(o for o, _ in seen[t])
        new = statistics.median(n for _, n in seen[t])
        print(f"threads {t}: median old {old:,.0f}  new {new:,.0f} steps/s; median ratio "
              f"{statistics.median(ratios[t]):.3f} (range {min(ratios[t]):.3f}-{max(ratios[t]):.3f})")


if __name__ == "__main__":
    main()
