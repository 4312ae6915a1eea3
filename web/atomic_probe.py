"""What viser sends while a thread makes atomic updates back to back (``web.frame_loop.frame_pause``).

    python -m web.atomic_probe [--block-ms 20] [--pause-ms 0] [--seconds 6]

A thread holds ``server.atomic()`` for ``--block-ms`` of CPU work (holding the GIL, as a frame's
posing does), moves a point cloud and sets a markdown text, then pauses ``--pause-ms``; one
websocket client counts the messages it receives. Prints one line: updates made, messages
received. Needs websockets (the bench extra).
"""

from __future__ import annotations

import argparse
import asyncio
import threading
import time

import numpy as np


def probe(block_s: float, pause_s: float, seconds: float) -> tuple[int, int]:
    """(updates made, websocket messages a client received) over ``seconds``."""
    import viser
    import websockets
    from websockets.typing import Subprotocol

    server = viser.ViserServer(port=0, verbose=False)
    text = server.gui.add_markdown("start")
    cloud = server.scene.add_point_cloud("/probe", points=np.zeros((1, 3)), colors=np.ones((1, 3)),
                                         point_size=0.01)
    stop = threading.Event()
    made = [0]

    def updates() -> None:
        while not stop.is_set():
            t0 = time.perf_counter()
            with server.atomic():
                while time.perf_counter() - t0 < block_s:
                    np.random.rand(64).sum()
                cloud.points = np.random.rand(10, 3).astype(np.float32)
            text.content = f"update {made[0]}"
            made[0] += 1
            stop.wait(pause_s)

    async def client() -> int:
        got = 0
        url = f"ws://127.0.0.1:{server.get_port()}"
        async with websockets.connect(url, subprotocols=[Subprotocol(f"viser-v{viser.__version__}")], max_size=None) as ws:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    await asyncio.wait_for(ws.recv(), timeout=0.5)
                except TimeoutError:
                    continue
                got += 1
        return got

    threading.Thread(target=updates, daemon=True).start()
    try:
        got = asyncio.run(client())
    finally:
        stop.set()
        server.stop()
    return made[0], got


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m web.atomic_probe", description=__doc__.split("\n\n")[0])
    p.add_argument("--block-ms", type=float, default=20.0, help="CPU work inside each atomic block [ms]")
    p.add_argument("--pause-ms", type=float, default=0.0, help="pause after each block [ms]")
    p.add_argument("--seconds", type=float, default=6.0)
    args = p.parse_args(argv)
    made, got = probe(args.block_ms / 1000, args.pause_ms / 1000, args.seconds)
    print(f"block {args.block_ms:g} ms, pause {args.pause_ms:g} ms, {args.seconds:g} s: "
          f"{made} updates made, {got} websocket messages received")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
