"""Measure the counterbalance of an earlier commit on today's robustness suite, with today's
yardstick, and write docs/robustness/<commit>.json (the baseline column of docs/robustness.md).

    python docs/robustness/at_commit.py f962740 [--jobs 2]

How: a detached git worktree of the commit; for every case that commit can play (QRIO, no
pushes: it has neither HOAP-2 nor scheduled pushes), its own loop runs on the case's motion (the
same file here and there; a generated walk is generated here, once) in the case's environment with
the case's joints and that commit's default settings, and saves the per-step servo targets of its
actual run. Those targets are played here on the same physics (the regular runs of both commits
are identical: checked for every case, the script stops if one is not) and measured by today's
balance measures. Replaying targets, not the commit's corrected.xml: before the held lean went
into the file's START_POSE, its corrected.xml did not hold the lean at t = 0, so it did not replay
its own actual run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

DRIVER = r"""
import json, sys
import numpy as np
args = json.loads(sys.argv[1])
from sim.motion import read_motion
from sim.runner import RunConfig
from sim.counterbalance import CorrectionConfig, counterbalance, _targets
config = RunConfig(wind=tuple(args["wind"]), wind_mode=args["wind_mode"], slope=args["slope"])
settings = CorrectionConfig(joints=tuple(args["joints"]))
res = counterbalance(read_motion(args["motion"]), config, settings)
dt = 0.001
t, q = _targets(res.trajectory, config, dt)
np.save(args["out"], q)
json.dump({"regular": res.regular.summary.to_dict(), "actual": res.actual.summary.to_dict(),
           "iterations": len(res.iterations)}, open(args["out"] + ".json", "w"))
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("commit")
    parser.add_argument("--jobs", type=int, default=2, help="cases at a time (default 2)")
    parser.add_argument("--out", help="the JSON file (default docs/robustness/<commit>.json)")
    args = parser.parse_args()

    import numpy as np

    from sim.motion import motion_to_bytes
    from sim.robot import Robot
    from sim.robustness import MOTIONS, load_suite
    from sim.runner import run
    from sim.sweep import _walk

    cases = [c for c in load_suite() if c.spec.robot == "qrio" and not c.spec.environment.pushes]
    tmp = Path(tempfile.mkdtemp(prefix=f"at_{args.commit}_"))
    tree = tmp / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), args.commit], check=True,
                   capture_output=True)
    try:
        def one(case):
            if case.motion:
                path = MOTIONS / case.motion
            else:
                path = tmp / f"{case.key()}.xml"
                path.write_bytes(motion_to_bytes(_walk(json.dumps(case.gait, sort_keys=True), "qrio")))
            env = case.spec.environment
            job = {"motion": str(path), "wind": list(env.wind), "wind_mode": env.wind_mode, "slope": env.slope,
                   "joints": list(case.spec.settings.joints), "out": str(tmp / case.key())}
            done = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(job)], cwd=tree, capture_output=True,
                                  text=True, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"})
            if done.returncode != 0:
                raise RuntimeError(f"{case.name}: {done.stderr.strip().splitlines()[-1]}")
            own = json.loads(Path(job["out"] + ".json").read_text())
            q = np.load(job["out"] + ".npy")
            config = case.spec.run_config()
            robot = Robot.load(env.slope, "qrio")
            t = np.arange(len(q)) * float(robot.model.opt.timestep)
            replay = run(None, config, robot=robot, targets=(t, q)).summary.to_dict()
            print(f"{case.name}: {own['regular']['fzmp_episodes']} -> {own['actual']['fzmp_episodes']} "
                  f"(its yardstick); today's: {replay['fzmp_episodes']} episodes, fell {replay['fell']}",
                  file=sys.stderr, flush=True)
            return case, own, replay

        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            results = list(pool.map(one, cases))
        # the regular runs must be the same physics in both commits
        from sim.experiments import run_experiment  # noqa: F401  (today's package loads)
        out = {}
        for case, own, replay in results:
            regular = run(_motion(case), case.spec.run_config()).summary.to_dict()
            for key in ("fell", "duration_s", "distance_m", "steps"):
                if regular[key] != own["regular"][key]:
                    raise SystemExit(f"{case.name}: the regular run differs between the commits ({key}: "
                                     f"{own['regular'][key]} there, {regular[key]} here)")
            out[case.name] = {"actual": replay, "own": own["actual"], "own_regular": own["regular"],
                              "iterations": own["iterations"]}
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)
    path = Path(args.out) if args.out else Path(__file__).resolve().parent / f"{args.commit}.json"
    path.write_text(json.dumps({"commit": args.commit, "command": f"python docs/robustness/at_commit.py {args.commit}",
                                "cases": out}, indent=1, sort_keys=True) + "\n")
    print(f"{len(out)} cases: {path}", file=sys.stderr)
    return 0


def _motion(case):
    import json as _json

    from sim.motion import parse_motion
    from sim.sweep import _walk

    if case.motion:
        return parse_motion(case.motion_xml(), source=case.motion, robot="qrio")
    return _walk(_json.dumps(case.gait, sort_keys=True), "qrio")


if __name__ == "__main__":
    sys.exit(main())
