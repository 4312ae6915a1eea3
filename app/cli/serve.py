"""``counterbalance serve``: the HTTP API and the browser view, until interrupted."""

from __future__ import annotations

import argparse
import signal
from pathlib import Path

from app.cli.common import DEFAULT_MOTION, UsageError, finite, port


def add_parser(sub) -> None:
    """Register the ``serve`` subcommand on an argparse subparsers object."""
    serve = sub.add_parser("serve", help="run the HTTP API and the browser view")
    serve.add_argument("--no-view", action="store_true", help="run the API alone, without the view")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    serve.add_argument("--api-port", type=port, default=8000, help="API port (default 8000)")
    serve.add_argument("--view-port", type=port, default=8080,
                       help="browser view port (default 8080)")
    serve.add_argument("--no-environment-map", dest="environment_map", action="store_false",
                       help="light the view's scene without its environment map (an HDR image): a "
                            "browser with no GPU then draws a new page at once instead of spending "
                            "seconds of CPU on the map")
    serve.add_argument("--workspace", default="workspace", metavar="DIR",
                       help="where edited motions, results and the run history live "
                            "(default ./workspace)")
    serve.add_argument("--quota-mb", type=finite, metavar="MB",
                       help="keep the ended jobs' files within this many MB: after each job the oldest "
                            "jobs' files go first, each removal logged (default: keep them all)")


def run(args: argparse.Namespace) -> int:
    """Run the API with uvicorn (and the view, unless --no-view) until interrupted
    (SIGINT/SIGTERM shut it down cleanly)."""
    import uvicorn

    from app.errors import AppError
    from app.main import create_app
    from app.store.storage import Storage

    workspace = Path(args.workspace)
    try:  # fail early, with one line, on a workspace that cannot be made or is in use
        probe = Storage(workspace)
        probe.acquire()
        probe.release()
    except AppError as exc:
        raise UsageError(str(exc)) from None
    view = None if args.no_view else {"host": args.host, "port": args.view_port,
                                       "default_motion": Path(DEFAULT_MOTION).stem,
                                       "environment_map": args.environment_map}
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
