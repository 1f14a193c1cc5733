#!/usr/bin/env python3
"""Do two clothlab binaries give the same positions? Runs every labs/*.toml (and any --set
variants) with each binary on 1 and 2 threads for --steps steps and prints, per run, whether the
dumped positions are bit-identical and the largest distance between them (m).

    benches/same_positions.py --new target/debug/clothlab --old /tmp/clothlab-before \
        [--steps 1500] [--variant sim.integrator=rk4 ...]

Exit 1 when a plain lab run differs between the binaries beyond --tol (default 0: bit for bit),
or any run differs between its 1- and 2-thread results."""
import argparse, glob, math, os, subprocess, sys, tempfile


def dump(binary, lab, steps, threads, sets, out):
    cmd = [binary, "run", lab, "--steps", str(steps), "--threads", str(threads),
           "--dump-positions", out]
    for s in sets:
        cmd += ["--set", s]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode not in (0, 3):  # 3: the run diverged (stiff.toml means to), positions kept
        sys.exit(f"{' '.join(cmd)}: exit {r.returncode}\n{r.stderr}")
    with open(out) as f:
        return f.read()


def distance(a, b):
    worst = 0.0
    for la, lb in zip(a.splitlines()[1:], b.splitlines()[1:]):  # after the x,y,z header
        pa, pb = [float(x) for x in la.split(",")], [float(x) for x in lb.split(",")]
        worst = max(worst, math.dist(pa, pb))
    return worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--new", required=True)
    ap.add_argument("--old", required=True)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--tol", type=float, default=0.0)
    ap.add_argument("--variant", action="append", default=[],
                    help="a --set KEY=VALUE run on every lab besides the plain one")
    ap.add_argument("--labs", default="labs/*.toml")
    a = ap.parse_args()
    bad = False
    with tempfile.TemporaryDirectory() as d:
        for lab in sorted(glob.glob(a.labs)):
            for sets in [[]] + [[v] for v in a.variant]:
                runs = {}
                for name, binary in (("new", a.new), ("old", a.old)):
                    for t in (1, 2):
                        runs[name, t] = dump(binary, lab, a.steps, t, sets,
                                             os.path.join(d, f"{name}{t}.csv"))
                threads_same = all(runs[n, 1] == runs[n, 2] for n in ("new", "old"))
                same = runs["new", 1] == runs["old", 1]
                dist = 0.0 if same else distance(runs["new", 1], runs["old", 1])
                label = os.path.basename(lab) + "".join(f" {s}" for s in sets)
                print(f"{label:48} {'identical' if same else f'differ {dist:.3e} m'}"
                      f"{'' if threads_same else '  1 vs 2 threads DIFFER'}", flush=True)
                bad |= not threads_same or (not sets and dist > a.tol)
    sys.exit(1 if bad else 0)


main()
