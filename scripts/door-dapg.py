#!/usr/bin/env python3
"""DAPG on door from the DAPG authors' 25 CyberGlove demonstrations, at hand_dapg's settings.

For each seed, runs (or resumes, so a run can be extended later)

    dexrec train --task door --demos recordings/fixtures/door-v0_demos.pickle \
        --iterations N --seed S --traj-per-iter 200 --bc-epochs 5 --threads T --out OUT/seed-S --resume

then reads every run's `log.jsonl` (one line per DAPG iteration: the success rate of that
iteration's 200 sampled trajectories, hand_dapg's `evaluate_success` on the training paths) and
the BC start (`bc.json` when the run wrote one), and writes

    OUT/curve.svg    success rate against iteration, one line per seed, the mean in black
    OUT/curve.md     the same as a table (every 5th iteration), for docs/door-dapg.md

`--dry-run` only estimates: it runs one iteration of one seed into a scratch directory, times it,
and prints the estimate for the whole request (seeds × iterations) without writing OUT.

    python3 scripts/door-dapg.py --iterations 50 --seeds 1 2 3 --out runs/door-dapg --dry-run
    python3 scripts/door-dapg.py --iterations 50 --seeds 1 2 3 --out runs/door-dapg

Standard library only; `--dexrec` names the binary (default: target/release/dexrec, what
`make build` makes).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEMOS = os.path.join(ROOT, "recordings", "fixtures", "door-v0_demos.pickle")
COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]


def train(dexrec, demos, out, seed, iterations, threads, traj):
    cmd = [dexrec, "train", "--task", "door", "--demos", demos, "--iterations", str(iterations),
           "--seed", str(seed), "--traj-per-iter", str(traj), "--bc-epochs", "5", "--checkpoint-every", "5",
           "--out", out]
    if threads:
        cmd += ["--threads", str(threads)]
    if os.path.exists(os.path.join(out, "log.jsonl")) or os.path.isdir(os.path.join(out, "checkpoints")):
        cmd.append("--resume")
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def read_log(run):
    rows = []
    path = os.path.join(run, "log.jsonl")
    if os.path.exists(path):
        with open(path) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    return rows


def read_bc(run):
    """The BC start's mean-action success on the run's evaluation states, from the newest
    checkpoint's trainer state (`bc.eval`), or None."""
    ckpts = os.path.join(run, "checkpoints")
    if not os.path.isdir(ckpts):
        return None
    states = sorted(n for n in os.listdir(ckpts) if n.endswith(".state.json"))
    if not states:
        return None
    with open(os.path.join(ckpts, states[-1])) as f:
        bc = json.load(f).get("bc") or {}
    return (bc.get("eval") or {}).get("success_rate")


def svg(curves, bc_rates, iterations):
    w, h, left, right, top, bottom = 640, 380, 56, 16, 34, 46
    pw, ph = w - left - right, h - top - bottom
    x = lambda it: left + pw * it / max(iterations, 1)
    y = lambda rate: top + ph * (1.0 - rate)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" '
           'font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<text x="{left}" y="20" font-size="14">DAPG on door from the 25 human demos '
           f'(hand_dapg settings), {len(curves)} seeds</text>']
    for k in range(0, 11, 2):
        r = k / 10
        out.append(f'<line x1="{left}" x2="{left + pw}" y1="{y(r):.1f}" y2="{y(r):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{left - 6}" y="{y(r) + 4:.1f}" text-anchor="end">{int(r * 100)}%</text>')
    step = 10 if iterations > 40 else 5
    for it in range(0, iterations + 1, step):
        out.append(f'<text x="{x(it):.1f}" y="{top + ph + 16}" text-anchor="middle">{it}</text>')
    out.append(f'<text x="{left + pw / 2}" y="{h - 8}" text-anchor="middle">DAPG iteration: success of its '
               '200 sampled trajectories (circles: the BC start, mean action, 25 states)</text>')
    out.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#444"/>')
    series = []
    for i, (seed, rows) in enumerate(curves):
        pts = [(r["iteration"], r["sampled_success_rate"]) for r in rows]
        series.append(pts)
        colour = COLOURS[i % len(COLOURS)]
        if bc_rates.get(seed) is not None:
            out.append(f'<circle cx="{x(0):.1f}" cy="{y(bc_rates[seed]):.1f}" r="4" fill="none" stroke="{colour}"/>')
        path = " ".join(f"{x(a):.1f},{y(b):.1f}" for a, b in pts)
        out.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="1.3"/>')
        out.append(f'<text x="{left + 8}" y="{top + 16 + 14 * i}" fill="{colour}">seed {seed}</text>')
    if series and all(series):
        n = min(len(s) for s in series)
        mean = [(series[0][k][0], sum(s[k][1] for s in series) / len(series)) for k in range(n)]
        path = " ".join(f"{x(a):.1f},{y(b):.1f}" for a, b in mean)
        out.append(f'<polyline points="{path}" fill="none" stroke="black" stroke-width="2.2"/>')
        out.append(f'<text x="{left + 8}" y="{top + 16 + 14 * len(series)}">mean</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def pct(v):
    return "–" if v is None else f"{100 * v:.0f}%"


def mean(vals):
    """The mean over the seeds, when every seed has a value."""
    if not vals or any(v is None for v in vals):
        return None
    return sum(vals) / len(vals)


def table(curves, bc_rates):
    """Per iteration and seed: the success of the 200 sampled (stochastic) trajectories, and in
    brackets the mean-action evaluation on 25 fixed v0 states where the run logged one; the BC
    start (mean action) first."""
    seeds = [s for s, _ in curves]
    bc = [bc_rates.get(s) for s in seeds]
    lines = ["| iteration | " + " | ".join(f"seed {s}" for s in seeds) + " | mean |",
             "|---|" + "---|" * (len(seeds) + 1),
             "| BC start | " + " | ".join(f"({pct(v)})" for v in bc) + f" | ({pct(mean(bc))}) |"]
    by_it = {}
    for s, rows in curves:
        for r in rows:
            by_it.setdefault(r["iteration"], {})[s] = (r["sampled_success_rate"], r.get("eval_success_rate"))
    last = max(by_it) if by_it else 0
    for it in sorted(by_it):
        if it % 5 and it != last:
            continue
        cells = [by_it[it].get(s, (None, None)) for s in seeds]
        m = (mean([c[0] for c in cells]), mean([c[1] for c in cells]))
        lines.append(f"| {it} | " + " | ".join(f"{pct(a)} ({pct(b)})" for a, b in cells)
                     + f" | {pct(m[0])} ({pct(m[1])}) |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dexrec", default=os.path.join(ROOT, "target", "release", "dexrec"))
    ap.add_argument("--demos", default=DEMOS)
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--traj-per-iter", type=int, default=200)
    ap.add_argument("--threads", type=int, default=0, help="0 = every core")
    ap.add_argument("--out", required=True)
    ap.add_argument("--dry-run", action="store_true", help="time one iteration and estimate the whole run")
    ap.add_argument("--plot-only", action="store_true", help="redraw OUT/curve.* from the runs already there")
    a = ap.parse_args()
    if a.dry_run:
        with tempfile.TemporaryDirectory() as scratch:
            t0 = time.monotonic()
            train(a.dexrec, a.demos, os.path.join(scratch, "run"), a.seeds[0], 1, a.threads, a.traj_per_iter)
            rows = read_log(os.path.join(scratch, "run"))
            whole = time.monotonic() - t0
            parts = ("time_sampling_s", "time_advantages_s", "time_npg_s", "time_vf_s", "time_eval_s")
            it_s = sum(rows[-1].get(k, 0.0) for k in parts) if rows else whole
            setup = max(whole - it_s, 0.0)
            total = len(a.seeds) * (setup + a.iterations * it_s)
            print(json.dumps({"one_iteration_s": round(it_s, 2), "setup_s": round(setup, 2),
                              "seeds": a.seeds, "iterations": a.iterations,
                              "estimate_min": round(total / 60, 1)}))
        return
    if not a.plot_only:
        for s in a.seeds:
            train(a.dexrec, a.demos, os.path.join(a.out, f"seed-{s}"), s, a.iterations, a.threads, a.traj_per_iter)
    curves = [(s, read_log(os.path.join(a.out, f"seed-{s}"))) for s in a.seeds]
    bc = {s: read_bc(os.path.join(a.out, f"seed-{s}")) for s in a.seeds}
    iterations = max([a.iterations] + [r["iteration"] for _, rows in curves for r in rows])
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "curve.svg"), "w") as f:
        f.write(svg(curves, bc, iterations))
    with open(os.path.join(a.out, "curve.md"), "w") as f:
        f.write(table(curves, bc))
    print(table(curves, bc))


if __name__ == "__main__":
    sys.exit(main())
