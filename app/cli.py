"""The ``counterbalance`` command line (also ``python -m app``).

Bad input exits with status 2 and one line on stderr that names the problem.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path
from typing import NoReturn

from app import bench_cmd, convert_cmd, experiment_cmd, gait_cmd, retention, robustness_cmd, suggest_cmd, sweep_cmd
from app.jsonsafe import dumps
from sim.errors import SimError
from sim.interpolate import METHODS

# Every subcommand module is imported above, so each must import only what its parser needs at
# the top (no MuJoCo, scipy or the engines): the help answers at once, and a subcommand loads the
# rest when it runs (tests/test_cli.py checks).

DEFAULT_MOTION = "walk.xml"


class UsageError(Exception):
    """Bad command-line input."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not argparse's usage block
        raise UsageError(message)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="counterbalance", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="play a motion headless and print its balance summary")
    run.add_argument("motion", nargs="?", default=None,
                     help=f"motion file (Figure 4.1 .xml or Webots .motion); default the robot's "
                          f"{DEFAULT_MOTION} (motions/{DEFAULT_MOTION} for QRIO)")
    add_robot_argument(run)
    run.add_argument("--wind", nargs=3, type=_finite, metavar=("FX", "FY", "FZ"), default=(0.0, 0.0, 0.0),
                     help="constant force on the trunk, world frame [N]; with --wind-mode aero the "
                          "air's velocity [m/s]")
    run.add_argument("--wind-mode", choices=("force", "aero"), default="force",
                     help="force: a constant force on the trunk; aero: MuJoCo's fluid model, air "
                          "moving at --wind [m/s] on every link")
    run.add_argument("--slope", type=_finite, default=0.0, help="ground slope [rad], downhill positive")
    add_push_argument(run)
    run.add_argument("--interp", default=None,
                     help=f"interpolation: {', '.join(METHODS)}; default the one the motion records "
                          "(a Webots .motion's: linear, as Webots plays it), else simple")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument("--trace", metavar="CSV", help="also write the per-step trace as CSV")
    serve = sub.add_parser("serve", help="run the HTTP API and the browser view")
    serve.add_argument("--no-view", action="store_true", help="run the API alone, without the view")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    serve.add_argument("--api-port", type=_port, default=8000, help="API port (default 8000)")
    serve.add_argument("--view-port", type=_port, default=8080,
                       help="browser view port (default 8080)")
    serve.add_argument("--workspace", default="workspace", metavar="DIR",
                       help="where edited motions, results and the run history live "
                            "(default ./workspace)")
    serve.add_argument("--quota-mb", type=_finite, metavar="MB",
                       help="keep the ended jobs' files within this many MB: after each job the oldest "
                            "jobs' files go first, each removal logged (default: keep them all)")
    gait_cmd.add_parser(sub)
    convert_cmd.add_parser(sub)
    experiment_cmd.add_parser(sub, _finite)
    bench_cmd.add_parser(sub)
    sweep_cmd.add_parser(sub)
    robustness_cmd.add_parser(sub)
    suggest_cmd.add_parser(sub, _finite)
    retention.add_parser(sub)
    return parser


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be 0..65535, got {value}")
    return value


def _cmd_serve(args: argparse.Namespace) -> int:
    """Run the API with uvicorn (and the view, unless --no-view) until interrupted
    (SIGINT/SIGTERM shut it down cleanly)."""
    import uvicorn

    from app.errors import AppError
    from app.main import create_app
    from app.storage import Storage

    workspace = Path(args.workspace)
    try:  # fail early, with one line, on a workspace that cannot be made or is in use
        probe = Storage(workspace)
        probe.acquire()
        probe.release()
    except AppError as exc:
        raise UsageError(str(exc)) from None
    view = None if args.no_view else {"host": args.host, "port": args.view_port,
                                       "default_motion": Path(DEFAULT_MOTION).stem}
    if args.quota_mb is not None and args.quota_mb < 0:
        raise UsageError(f"--quota-mb: must be >= 0, got {args.quota_mb}")
    app = create_app(workspace, warm=True, view=view,
                     quota_bytes=None if args.quota_mb is None else int(args.quota_mb * 1e6))
    # timeout_graceful_shutdown: an open event stream must not hold the shutdown until its job ends
    config = uvicorn.Config(app, host=args.host, port=args.api_port, log_level="warning",
                            access_log=False, timeout_graceful_shutdown=2)
    server = _make_server(config, app)
    _announce(server, args.host)
    # uvicorn handles SIGINT/SIGTERM itself (graceful shutdown: the lifespan stops the worker),
    # then re-raises the signal to the handler it found. Ours ignores that second delivery, so the
    # process ends normally (status 0, atexit and multiprocessing clean-up run).
    previous = {sig: signal.signal(sig, _after_shutdown) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0 if server.started else 2


def _make_server(config, app):
    """uvicorn's server, telling the app when a shutdown starts so that its event streams end
    (uvicorn waits for open responses before it runs the lifespan shutdown)."""
    import uvicorn

    from app.main import request_stop

    class Server(uvicorn.Server):
        def handle_exit(self, sig, frame) -> None:
            request_stop(app)
            super().handle_exit(sig, frame)

    return Server(config)


def _after_shutdown(signum: int, frame: object) -> None:
    """The signal uvicorn re-raises once it has shut down: nothing left to do."""


def _announce(server, host: str) -> None:
    """Print the API's URL once uvicorn listens (the port may be 0: the OS picks one)."""
    original = server.startup

    async def startup(sockets=None):
        await original(sockets=sockets)
        if server.started:
            port = server.servers[0].sockets[0].getsockname()[1] if server.servers else "?"
            shown = f"[{host}]" if ":" in host else host
            print(f"counterbalance API: http://{shown}:{port} (docs at /docs)", flush=True)

    server.startup = startup


def _cmd_run(args: argparse.Namespace) -> int:
    from sim.counterbalance import CorrectionConfig
    from sim.environment import Environment
    from sim.robots import robot_spec
    from sim.runner import run
    from sim.spec import RunSpec
    from sim.trace_io import write_trace_csv

    if args.interp is not None and args.interp not in METHODS:
        raise UsageError(f"unknown interpolation {args.interp!r}; choose one of {', '.join(METHODS)}")
    path = args.motion or str(default_motion(args.robot))
    motion = read_any_motion(path, robot=args.robot)
    try:
        spec = RunSpec(motion=_motion_name(path), robot=motion.robot,
                       environment=Environment(wind=tuple(args.wind), wind_mode=args.wind_mode, slope=args.slope,
                                               pushes=pushes_of(args.push)),
                       settings=CorrectionConfig(interp=args.interp or motion.interp or "simple",
                                                 joints=robot_spec(motion.robot).role("torso")))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    result = run(motion, spec.run_config())
    if args.trace:
        write_trace_csv(result.trace, args.trace)
    summary = result.summary.to_dict()
    if args.json:
        print(dumps(summary, indent=2))
    else:
        width = max(len(k) for k in summary)
        for key, value in summary.items():
            print(f"{key:<{width}}  {value}")
    if result.summary.over_speed_joints:  # the report a user must not miss, also beside --json
        print(f"counterbalance: note: {speed_line(result.summary)}", file=sys.stderr)
    for key, why in result.summary.notes.items():
        print(f"counterbalance: note: {key}: {why}", file=sys.stderr)
    return 0


def speed_line(summary) -> str:
    """The summary's commanded-speed report as one line (joint, time, speed)."""
    s = summary
    if not s.over_speed_joints:
        return (f"peak commanded speed {s.peak_speed_rad_s:.2f} rad/s ({s.peak_speed_joint} at "
                f"{s.peak_speed_t_s:.3f} s): within the motors' limits")
    return (f"the motion commands {s.over_speed_joints} joint(s) faster than their motors turn: "
            f"{s.peak_speed_joint} at {s.peak_speed_t_s:.3f} s at {s.peak_speed_rad_s:.2f} rad/s "
            "(the motors lag behind there)")


def read_any_motion(path: str, robot: str | None = None):
    """A motion file by its extension: a Webots ``.motion`` (it plays as Webots plays it) or
    Figure 4.1 XML (any other name)."""
    if Path(path).suffix.lower() == ".motion":
        from sim.motion.webots import read_webots_motion

        return read_webots_motion(path, robot=robot)
    from sim.motion import read_motion

    return read_motion(path, robot=robot)


def add_robot_argument(parser) -> None:
    """``--robot NAME``: which robot (``sim.robots``); a motion file is read for it."""
    from sim.robots import ROBOT_NAMES

    parser.add_argument("--robot", choices=ROBOT_NAMES, default=None,
                        help="the robot (default: the motion file's, QRIO for a file that names none)")


def default_motion(robot: str | None, name: str = DEFAULT_MOTION) -> Path:
    """The shipped motion ``name`` of ``robot`` (QRIO if None): in ``RobotSpec.motions``."""
    from sim.robots import robot_spec

    return robot_spec(robot).motions / name


def add_push_argument(parser) -> None:
    """``--push T BODY FX FY FZ DURATION`` (repeatable): a scheduled push."""
    parser.add_argument("--push", nargs=6, action="append", default=[],
                        metavar=("T", "BODY", "FX", "FY", "FZ", "DURATION"),
                        help="push BODY's centre of mass with the world-frame force (FX, FY, FZ) [N] "
                             "from T [s] (motion time) for DURATION [s]; repeatable")


def pushes_of(items) -> tuple:
    """The ``--push`` values as ``sim.environment.Push`` objects (UsageError naming a bad one)."""
    from sim.environment import Push

    out = []
    for k, (t, body, fx, fy, fz, duration) in enumerate(items or ()):
        try:
            out.append(Push(start_s=_finite(t), body=body, force=(_finite(fx), _finite(fy), _finite(fz)),
                            duration_s=_finite(duration)))
        except (argparse.ArgumentTypeError, ValueError) as exc:
            raise UsageError(f"--push {k + 1}: {exc}") from None
    return tuple(out)


def _motion_name(path: str) -> str:
    """A motion name for the run specification from a file's stem (any character outside the
    name pattern becomes '_')."""
    import re

    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(path).stem)[:64] or "motion"
    return stem if stem[0].isalnum() else "m" + stem[:63]


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    try:
        args = build_parser().parse_args(argv)
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "serve":
            return _cmd_serve(args)
        if args.command == "gait":
            return gait_cmd.run(args)
        if args.command == "convert":
            return convert_cmd.run(args)
        if args.command == "experiment":
            return experiment_cmd.run(args, UsageError)
        if args.command == "bench":
            return bench_cmd.run(args)
        if args.command == "sweep":
            return sweep_cmd.run(args, UsageError)
        if args.command == "suggest":
            return suggest_cmd.run(args, UsageError)
        if args.command == "robustness":
            return robustness_cmd.run(args, UsageError)
        if args.command == "gc":
            return retention.run(args, UsageError)
        raise UsageError(f"unknown command {args.command!r}")
    except UsageError as exc:
        print(f"counterbalance: error: {exc}", file=sys.stderr)
        return 2
    except (SimError, ValueError, OSError) as exc:
        print(f"counterbalance: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
