"""Every shipped lab's trim tables, written into docs/trim.md: the tables section's generator.

    python3 benches/trim_tables.py [--bin target/release/clothlab] [--jobs 1]
        [--tolerances 1e-2,1e-3] [--lab pinned2 ...] [--keep DIR | --from DIR]
        [--write docs/trim.md]

Runs `clothlab trim labs/LAB.toml --tolerance E --json` for every lab and tolerance (`--jobs`
at a time), timing each, and prints the section "## The tables" as markdown: when the trims
ran, how long each took, the Provot rows of every lab side by side, and each lab's full table.
With `--write FILE` it replaces everything from FILE's line "## The tables" to its end (the
prose above it is kept) by a temp file renamed over FILE, so FILE is never half-written.
`--keep DIR` also saves each trim's JSON, wall time and exit status there; `--from DIR` writes
the section from those instead of running the trims again.
Errors and verdicts are results; costs are one run's timings on the machine as loaded.
"""

import argparse
import concurrent.futures
import datetime
import json
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
# The order the prose of docs/trim.md reads them in: hanging cloths, then contact and tearing.
LABS = ["pinned2", "pinned4", "wind", "warp_bench", "stiff", "self_collision", "sphere",
        "plane", "box", "tear", "reference", "capsule"]
HEADING = "## The tables"


def made_with(binary):
    """The commit and the binary's version the trims ran with."""
    version = subprocess.run([binary, "--version"], capture_output=True, text=True).stdout.strip()
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    return {"commit": commit, "version": version, "date": str(datetime.date.today())}


def trim(binary, lab, tolerance):
    cmd = [binary, "trim", os.path.join(ROOT, "labs", lab + ".toml"), "--tolerance", tolerance,
           "--json"]
    start = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.monotonic() - start
    try:
        result = json.loads(done.stdout)
    except json.JSONDecodeError:
        sys.exit(f"{' '.join(cmd)} exited {done.returncode} without JSON:\n{done.stderr}")
    return {"lab": lab, "tolerance": tolerance, "rc": done.returncode, "wall": wall,
            "result": result}


def own_error(reference):
    """The reference's own error as trim judges it: the larger of the end time's and the frames'."""
    return max(reference["error"], reference["error_frames"])


def num(x):
    return "exploded" if x is None else f"{x:.2e}"


def cost(x):
    return "—" if x is None else f"{x:.3g}"


def speedup(x):
    return "—" if x is None else f"{x:.2f}×"


def provot_rows(rows):
    """The lab's rows with the pass on (exact, then one sweep), by their edits."""
    exact = one = None
    for row in rows:
        if row["part"] != "provot":
            continue
        if dict(row["edits"]).get("sim.provot_sweeps") == "1":
            one = row
        else:
            exact = row
    return exact, one


def lab_table(run):
    r = run["result"]
    ref = r["reference"]
    by_stats = r["by_statistics"]
    out = [f"### {run['lab']} at {run['tolerance']}", ""]
    out.append(
        f"Reference {ref['method']} at dt {ref['dt']:.3e} s over {r['until']:g} s "
        f"({r['samples']} samples), its own error {own_error(ref):.2g}; compared by "
        f"{'statistics' if by_stats else 'trajectories'}; the trim took {run['wall']:.0f} s "
        f"(rc={run['rc']}).")
    out.append("")
    if by_stats:
        out += ["| change | error | traj | cost (s/s) | speed-up | verdict |",
                "|---|---:|---:|---:|---:|---|"]
    else:
        out += ["| change | error | cost (s/s) | speed-up | verdict |",
                "|---|---:|---:|---:|---|"]
    for row in r["rows"]:
        cells = [row["change"], num(row["error"])]
        if by_stats:
            cells.append(num(row["trajectory_error"]))
        cells += [cost(row["cost"]), speedup(row["speedup"]), row["verdict"]]
        out.append("| " + " | ".join(cells) + " |")
    chosen = r["rows"][-1]
    edits = ", ".join(f"`{k} = {v}`" for k, v in chosen["edits"]) or "nothing"
    out += ["", f"Chosen ({chosen['verdict']}): {edits}.", ""]
    return out


def section(runs):
    made, jobs = runs[0]["made"], runs[0]["jobs"]
    out = [HEADING, "",
           f"Made by `python3 benches/trim_tables.py --jobs {jobs} --write docs/trim.md` "
           f"on {made['date']} at {made['commit']} ({made['version']}, {platform.machine()}, "
           f"{os.cpu_count()} cores, {jobs} trim(s) at a time, each on 1 thread). Errors and "
           f"verdicts are results; costs are one run's timings.", "",
           "### Time each trim took", "",
           "| lab | tolerance | wall time | rc |", "|---|---|---:|---:|"]
    for run in runs:
        out.append(f"| {run['lab']} | {run['tolerance']} | {run['wall']:.0f} s | {run['rc']} |")
    out += ["", "### The Provot rows side by side", "",
            "Each lab's two Provot rows at the first tolerance: the pass on (the exact bound, "
            "then one sweep) against the pass-off reference, beside the lab as trim runs it.", "",
            "| lab | reference's own error | as trim runs it | pass on, exact | pass on, one sweep "
            "| one sweep's verdict | one sweep's cost ÷ the exact pass's |",
            "|---|---:|---:|---:|---:|---|---:|"]
    first = runs[0]["tolerance"]
    for run in runs:
        if run["tolerance"] != first:
            continue
        r = run["result"]
        name = run["lab"] + (" (statistics)" if r["by_statistics"] else "")
        exact, one = provot_rows(r["rows"])
        base = num(r["rows"][0]["error"])
        if exact is None:
            out.append(f"| {name} | {own_error(r['reference']):.2e} | {base} | (no pass) | | | |")
            continue
        ratio = ("—" if None in (one["cost"], exact["cost"])
                 else f"{one['cost'] / exact['cost']:.2f}")
        out.append(f"| {name} | {own_error(r['reference']):.2e} | {base} | {num(exact['error'])} "
                   f"| {num(one['error'])} | {one['verdict']} | {ratio} |")
    out.append("")
    for run in runs:
        out += lab_table(run)
    return "\n".join(out).rstrip() + "\n"


def write(path, text):
    with open(path) as f:
        old = f.read()
    at = old.find("\n" + HEADING + "\n")
    if at < 0:
        sys.exit(f"{path}: no line {HEADING!r} to replace from")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(old[:at + 1] + text)
    os.replace(tmp, path)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "clothlab"))
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--tolerances", default="1e-2,1e-3")
    p.add_argument("--lab", action="append", help="a lab's name without .toml (default: all)")
    p.add_argument("--keep", metavar="DIR", help="save each trim's result in DIR")
    p.add_argument("--from", dest="source", metavar="DIR", help="the results --keep saved")
    p.add_argument("--write", metavar="FILE")
    a = p.parse_args()
    cases = [(lab, t) for lab in (a.lab or LABS) for t in a.tolerances.split(",")]
    saved = lambda d, lab, t: os.path.join(d, f"{lab}-{t}.json")
    if a.source:
        runs = []
        for lab, t in cases:
            with open(saved(a.source, lab, t)) as f:
                runs.append(json.load(f))
    else:
        if a.keep:
            os.makedirs(a.keep, exist_ok=True)
        made = made_with(a.bin)
        with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
            futures = [pool.submit(trim, a.bin, lab, t) for lab, t in cases]
            runs = []
            for (lab, t), fut in zip(cases, futures):
                runs.append(dict(fut.result(), made=made, jobs=a.jobs))
                if a.keep:
                    with open(saved(a.keep, lab, t), "w") as f:
                        json.dump(runs[-1], f)
                print(f"{lab} at {t}: {runs[-1]['wall']:.0f} s (rc={runs[-1]['rc']})",
                      file=sys.stderr, flush=True)
    text = section(runs)
    if a.write:
        write(a.write, text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main()
