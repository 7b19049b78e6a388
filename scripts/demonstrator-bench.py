#!/usr/bin/env python3
"""How often the live simulated demonstrator succeeds through a real daemon, in real time.

Starts `dexrec serve --demonstrator D --noise N --seed S --max-steps 200` on a free port with a
fresh data dir, then N times: reset to a random full-space state (`{"cmd": "reset", "mode":
"full"}`, the daemon's seeded sampler), wait while armed, start, wait for the 200-step episode to
end by itself (2 s of real time), save, and read the saved demo's `success` (the store's summary:
more than 25 goal steps). Prints each episode, then the count, the failures' reasons (final
ball-to-target distance, goal steps, the hand status seen while recording) and the loop's
frame-to-tick latency and period figures from `/api/status`.

    python3 scripts/demonstrator-bench.py --episodes 50 --noise low            # release build
    python3 scripts/demonstrator-bench.py --dexrec target/debug/dexrec --episodes 5 --json

Standard library only. The daemon runs with --no-realtime unless --realtime is given.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

TOKEN = "demonstrator-bench"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dexrec", default="target/release/dexrec", help="the binary (default: %(default)s)")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--demonstrator", default="human", choices=["human", "scripted", "expert"])
    ap.add_argument("--noise", default="low", choices=["none", "low", "medium", "high"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--armed-s", type=float, default=0.5, help="time armed before start (s)")
    ap.add_argument("--realtime", action="store_true", help="let the daemon try SCHED_FIFO")
    ap.add_argument("--json", action="store_true", help="one JSON object at the end")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="dexrec-bench-") as data:
        cmd = [args.dexrec, "serve", "--listen", "127.0.0.1:0", "--token", TOKEN, "--data", data,
               "--demonstrator", args.demonstrator, "--noise", args.noise, "--seed", str(args.seed),
               "--max-steps", "200", "--workers", "0"]
        if not args.realtime:
            cmd.append("--no-realtime")
        daemon = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            line = daemon.stdout.readline()
            base = line.strip().rsplit(" ", 1)[-1].split("/?")[0]
            if not base.startswith("http://"):
                sys.exit(f"unexpected first line from dexrec serve: {line!r}")
            report = run(base, args)
        finally:
            daemon.terminate()
            daemon.wait(timeout=30)
    if args.json:
        print(json.dumps(report))
    else:
        print(f"{report['successes']}/{report['episodes']} succeeded "
              f"({args.demonstrator}, noise {args.noise}, seed {args.seed})")
        for f in report["failures"]:
            print(f"  failed: episode {f['episode']} init {f['init']}: ball {f['obj_target_m']:.3f} m from the "
                  f"target at the end, {f['goal_steps']} goal steps, hand status while recording {f['hand_status']}")
        print("loop:", json.dumps(report["stats"]))


def request(base, method, path, body=None):
    req = urllib.request.Request(base + path, method=method, headers={"Authorization": f"Bearer {TOKEN}"})
    data = None if body is None else json.dumps(body).encode()
    try:
        with urllib.request.urlopen(req, data=data, timeout=30) as r:
            return json.loads(r.read())
    except urllib.error.HTTPError as e:
        sys.exit(f"{method} {path} {body}: {e.code} {e.read().decode()}")


def control(base, cmd):
    return request(base, "POST", "/api/control", cmd)


def status(base):
    return request(base, "GET", "/api/status")


def wait_for(base, pred, what, limit_s=60):
    t = time.monotonic()
    while True:
        s = status(base)
        if pred(s):
            return s
        if time.monotonic() - t > limit_s:
            sys.exit(f"timed out waiting for {what}: {s}")
        time.sleep(0.02)


def run(base, args):
    wait_for(base, lambda s: s["frames"] > 0, "the first frame")
    episodes, failures = [], []
    for i in range(args.episodes):
        armed = control(base, {"cmd": "reset", "mode": "full"})
        time.sleep(args.armed_s)
        control(base, {"cmd": "start", "operator": "bench"})
        seen = {}
        while True:
            s = status(base)
            if s["phase"] == "recording":
                seen[s["hand_status"]] = seen.get(s["hand_status"], 0) + 1
            if s["phase"] == "stopped":
                break
            time.sleep(0.02)
        saved = control(base, {"cmd": "save"})
        demo = saved["demo"]
        e = {"episode": i, "init": armed["init"], "success": demo["success"], "steps": demo["steps"],
             "goal_steps": s["progress"]["goal_steps"], "obj_target_m": s["obj_target_m"], "hand_status": seen}
        episodes.append(e)
        if not demo["success"]:
            failures.append(e)
        if not args.json:
            print(f"episode {i}: {'success' if demo['success'] else 'FAILED'}, {e['goal_steps']} goal steps, "
                  f"ball {e['obj_target_m']:.3f} m from the target", flush=True)
    stats = status(base)["stats"]
    return {"demonstrator": args.demonstrator, "noise": args.noise, "seed": args.seed,
            "episodes": len(episodes), "successes": sum(e["success"] for e in episodes),
            "failures": failures, "stats": stats, "per_episode": episodes}


if __name__ == "__main__":
    main()
