"""docs/how-to/add-a-robot.md followed once: a toy biped (tests/data/toyrobot: a table, a model
generator and its MJCF, a description, motions of its own) registered from outside the tree by
the environment variable alone, then walked through the command line, a real server's API and
the view's Robot selector.

Everything that sees the toy runs in a subprocess with ``COUNTERBALANCE_ROBOTS=toyrobot``: the
registry is read once at import, and this process's robots stay the built-in two.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import httpx
import pytest

from tests.test_api_support import ROOT, SUMMARY_KEYS, free_port, wait_job

pytestmark = pytest.mark.slow  # a walk, a server with its worker, and a view: about 30 s

DATA = ROOT / "tests" / "data"
TOY = DATA / "toyrobot"


def toy_env(modules: str = "toyrobot") -> dict[str, str]:
    """This environment with the toy's package importable and registered."""
    path = os.pathsep.join(p for p in (str(DATA), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path, "COUNTERBALANCE_ROBOTS": modules}


def python(code: str, modules: str = "toyrobot") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          cwd=ROOT, env=toy_env(modules), timeout=180)


def test_the_toy_is_registered_and_its_model_is_what_its_generator_writes():
    out = python("""
        import json
        from sim.experiments import presets
        from sim.robots import ROBOT_NAMES, robot_spec
        toy = robot_spec("toy")
        print(json.dumps({"robots": ROBOT_NAMES, "joints": toy.n_joints, "presets": list(presets("toy")),
                          "same": toy.build_mjcf() == toy.model_path.read_text(),
                          "motions": str(toy.motions)}))
    """)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got == {"robots": ["qrio", "hoap2", "toy"], "joints": 14, "presets": [], "same": True,
                   "motions": str(TOY / "motions")}


def test_the_toys_description_is_consistent_with_its_model():
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "tests/test_robots.py::test_a_description_is_consistent_with_its_model[toy]"],
                         capture_output=True, text=True, cwd=ROOT, env=toy_env(), timeout=180)
    assert out.returncode == 0 and "1 passed" in out.stdout, out.stdout + out.stderr


def test_the_toy_walks_from_the_command_line():
    out = subprocess.run([sys.executable, "-m", "app", "run", str(TOY / "motions" / "walk.xml"), "--json"],
                         capture_output=True, text=True, cwd=ROOT, env=toy_env(), timeout=180)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["fell"] is False and summary["outcome"] == "completed"
    assert summary["fzmp_episodes"] == 0 and summary["steps_taken"] == 5
    assert 0.10 < summary["distance_m"] < 0.13  # 4 steps of 0.03 m and the closing step


def test_bench_refuses_a_robot_without_the_presets_it_times_in_one_line():
    out = subprocess.run([sys.executable, "-m", "app", "bench", "--robot", "toy", "--quick"], capture_output=True,
                         text=True, cwd=ROOT, env=toy_env(), timeout=180)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.strip().splitlines() == [
        "counterbalance: error: bench times the presets exp1, exp2, exp3, exp4, and robot 'toy' has none"]


def test_a_real_server_switches_to_the_toy_and_runs_a_job_on_it(tmp_path):
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--no-view", "--api-port", str(port),
                             "--workspace", str(tmp_path / "ws")], cwd=ROOT, env=toy_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip(), proc.communicate()[1]  # it listens
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10) as http:
            robots = {r["name"]: r for r in http.get("/api/robots").json()}
            assert list(robots) == ["qrio", "hoap2", "toy"]
            assert robots["toy"]["title"] == "Toy biped (tests)" and robots["toy"]["presets"] == []
            assert len(robots["toy"]["joints"]) == 14
            state = http.put("/api/session", json={"robot": "toy"}).json()
            assert (state["robot"], state["motion"]) == ("toy", "toy_stand")
            assert state["settings"]["joints"] == ["trunk_pitch"]  # its torso: QRIO's are not its joints
            assert {"toy_stand", "toy_walk"} <= {m["name"] for m in http.get("/api/motions").json()}
            r = http.post("/api/jobs", json={"kind": "regular", "motion": "toy_walk"})
            assert r.status_code == 202, r.text
            job = wait_job(http, r.json()["id"], timeout=180)
        assert job["state"] == "done" and job["robot"] == "toy", job
        assert list(job["summary"]) == SUMMARY_KEYS
        assert job["summary"]["fell"] is False and job["summary"]["steps_taken"] == 5
    finally:
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(30)
    assert code == 0, proc.communicate()[1]


def test_the_views_robot_selector_offers_the_toy(tmp_path):
    out = python(f"""
        import json
        from app.service import Service
        from app.session import Session
        from app.store.storage import Storage
        from web.view import View
        session = Session(Storage({str(tmp_path / "ws")!r}))
        session.storage.acquire()
        view = View(Service(session), port=0)
        tab = view.open_tab(view.server.gui, "no browser")
        print("ROBOTS", json.dumps(list(tab.g_robot.options)))
        view.close()
        session.storage.release()
    """)
    assert out.returncode == 0, out.stderr
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("ROBOTS "))  # viser prints too
    assert json.loads(line.removeprefix("ROBOTS ")) == ["qrio", "hoap2", "toy"]


def test_an_installed_packages_entry_point_registers_the_toy_too(tmp_path):
    dist = tmp_path / "toyrobot-1.0.dist-info"  # what pip writes for a [project.entry-points] table
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: toyrobot\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[counterbalance.robots]\ntoy = toyrobot\n")
    env = toy_env("")
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    out = subprocess.run([sys.executable, "-c", "from sim.robots import ROBOT_NAMES; print(*ROBOT_NAMES)"],
                         capture_output=True, text=True, cwd=ROOT, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["qrio", "hoap2", "toy"]


@pytest.mark.parametrize(("modules", "message"), [
    ("no_such_robot_module", "robot module 'no_such_robot_module' (from COUNTERBALANCE_ROBOTS) failed to "
                             "import: ModuleNotFoundError"),
    ("toyrobot.table", "robot module 'toyrobot.table' (from COUNTERBALANCE_ROBOTS) defines no ROBOT: RobotSpec"),
    ("toyrobot,clash", "robot module 'clash' (from COUNTERBALANCE_ROBOTS) defines robot 'toy', a name "
                       "another robot has"),
])
def test_a_bad_registration_is_one_line_naming_the_module(tmp_path, modules, message):
    # another robot called toy, by another module
    (tmp_path / "clash.py").write_text("import dataclasses\nfrom toyrobot import ROBOT as TOY\n\n"
                                       "ROBOT = dataclasses.replace(TOY, title='another toy')\n")
    env = toy_env(modules)
    env["PYTHONPATH"] += os.pathsep + str(tmp_path)
    out = subprocess.run([sys.executable, "-c", "import sim.robots"], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=60)
    assert out.returncode != 0
    assert out.stderr.strip().splitlines()[-1].startswith("sim.errors.RobotRegistrationError: " + message), out.stderr


def test_the_command_line_says_a_bad_registration_in_one_line():
    out = subprocess.run([sys.executable, "-m", "app", "run", "--help"], capture_output=True, text=True,
                         cwd=ROOT, env=toy_env("no_such_robot_module"), timeout=60)
    assert out.returncode == 2
    assert out.stderr.splitlines() == ["counterbalance: error: robot module 'no_such_robot_module' (from "
                                       "COUNTERBALANCE_ROBOTS) failed to import: ModuleNotFoundError: No "
                                       "module named 'no_such_robot_module'"]
