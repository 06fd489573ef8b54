"""Example client of the ``run-pipeline serve`` websocket API (docs/live.md).

Start a server (``run-pipeline serve configs/happiness.yaml``), then::

    .venv/bin/python scripts/ws_client.py '{"aus": {"12": 0.8, "L4": "C"}, "camera": {"yaw": 20}}'

It sends the message, waits for the refined frame (the quick one comes first and is
reported too), writes ``live.jpg`` and ``live.json`` (the label) into ``--out`` and
prints the round-trip times. ``--action snapshot`` or ``save`` asks the server to write
the frame or a YAML config under the job's ``live/`` folder instead.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import sys
import time
from pathlib import Path


async def talk(url: str, message: dict, out: Path) -> int:
    import aiohttp

    async with aiohttp.ClientSession() as session, session.ws_connect(url) as ws:
        started = time.perf_counter()
        await ws.send_str(json.dumps(message))
        async for frame in ws:
            reply = json.loads(frame.data)
            if reply.get("id") != message["id"]:
                continue
            elapsed = time.perf_counter() - started
            if reply["type"] == "error":
                print("\n".join(reply["errors"]), file=sys.stderr)
                return 2
            if reply["type"] == "frame":
                print(f"{reply['stage']} frame after {elapsed:.3f} s "
                      f"(server: {reply['seconds']['total']:.3f} s)")  # fmt: skip
                if reply["stage"] != "preview":
                    continue
                out.mkdir(parents=True, exist_ok=True)
                (out / "live.jpg").write_bytes(base64.b64decode(reply["jpeg"]))
                (out / "live.json").write_text(json.dumps(reply["label"], indent=1))
                aus = ", ".join(f"{k} {v:g}" for k, v in reply["label"]["aus"].items())
                print(f"wrote {out / 'live.jpg'} and live.json; AUs: {aus or 'none'}")
            elif reply["type"] == "saved":
                print(f"server wrote {', '.join(reply['files'].values())} in {reply['folder']}")
            elif reply["type"] == "yaml":
                print(f"server wrote {reply['path']}; render it with run-pipeline {reply['path']}")
            return 0
    return 1


def main() -> int:
    p = argparse.ArgumentParser(description="Send one message to run-pipeline serve.")
    p.add_argument("message", nargs="?", default='{"aus": {"12": 0.8, "L4": "C"}}',
                   help="a JSON message (see docs/live.md)")  # fmt: skip
    p.add_argument("--url", default="ws://127.0.0.1:8750/ws")
    p.add_argument("--action", choices=("render", "snapshot", "save"), default="render")
    p.add_argument("--out", type=Path, default=Path("."), help="folder for live.jpg/live.json")
    args = p.parse_args()
    message = {**json.loads(args.message), "id": 1, "action": args.action}
    return asyncio.run(talk(args.url, message, args.out))


if __name__ == "__main__":
    sys.exit(main())
