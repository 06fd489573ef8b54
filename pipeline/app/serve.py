"""``run-pipeline serve CONFIG``: author an expression live in the browser.

A local aiohttp app: the page at ``/`` and the websocket ``/ws`` it talks to, which is also
the API (docs/live.md). Each message is validated as a config built from the starting one,
then rendered progressively by one thread: a quick stage, then the refined one.
"""

from __future__ import annotations

import asyncio
import base64
import copy
import dataclasses
import difflib
import itertools
import json
import os
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from pipeline import config
from pipeline.app.console import LOG, exit_status, route_log, say
from pipeline.config.messages import key_paths
from pipeline.config.person import BEARD_STYLES, SCALP_STYLES
from pipeline.errors import ConfigError, MimikaError, OutputError, excerpt
from pipeline.files import inside, write_bytes, write_json
from pipeline.motion import facs
from pipeline.outputs import writers

QUICK_SPP = 4
"""Samples of the first image after a change: ~0.3 s at 256x256 on 2 cores."""
PREVIEW = config.QUALITY_PRESETS["preview"]
"""What idle time refines toward: the ``preview`` preset (its spp + denoising)."""
LIVE_POSE = "live"
"""Name of the pose a message becomes (in the live config and in saved YAML)."""
MESSAGE = "message"
"""Where message problems are said to be, in place of a config file."""
MAX_MESSAGE_BYTES = 64 * 1024
MAX_MESSAGE_DEPTH = 6
"""A message nests at most this deep (``{"camera": {"target": [...]}}`` is 3)."""
MAX_ID_CHARS = 64
ACTIONS = ("render", "snapshot", "save")
POSE_KEYS = config.POSE_KEYS
CAMERA_KEYS = ("yaw", "pitch", "distance", "fov", "target")
HEAD_KEYS = ("hair", "beard")
"""Message keys that pick the person's strand hair (``head.hair``, ``head.beard``)."""
MESSAGE_KEYS = ("id", "action", "frame", *POSE_KEYS, "camera", "lighting", "mode", *HEAD_KEYS)
SEED_KEYS = ("qa", "ws", "ed", "rf", "tg")
"""Raise/lower key pairs of the seed's viewer, for the config's first five zones."""
MAX_SCENES = 4
"""Scenes (one per lighting, mode and groom) kept loaded; the least recently used goes
first."""
MAX_GROOMS = 4
"""Groomed rigs kept (a groom takes seconds to grow); the least recently used goes first."""
WEB = Path(__file__).resolve().parent / "web"
WEB_FILES = {"index.html": "text/html", "app.js": "text/javascript", "style.css": "text/css"}


@dataclass(frozen=True)
class Stage:
    """One step of the progressive render."""

    name: str
    spp: int
    denoise: bool


STAGES = (Stage("quick", QUICK_SPP, False), Stage("preview", PREVIEW["spp"], PREVIEW["denoise"]))


# --------------------------------------------------------------------------- messages


def parse_message(text: str | bytes) -> dict[str, Any]:
    """A websocket message as a dict whose top-level keys are all ``MESSAGE_KEYS``.

    Raises ``ConfigError`` (one line per problem, ``message: key: ...``) for bytes, text
    over ``MAX_MESSAGE_BYTES``, malformed JSON, anything but an object, nesting deeper
    than ``MAX_MESSAGE_DEPTH``, unknown keys, and a bad ``id`` or ``action``.
    """
    if isinstance(text, bytes | bytearray):
        raise ConfigError([f"{MESSAGE}: <root>: expected a JSON text message, got binary"])
    if len(text) > MAX_MESSAGE_BYTES or len(text.encode("utf-8", "replace")) > MAX_MESSAGE_BYTES:
        raise ConfigError([f"{MESSAGE}: <root>: longer than {MAX_MESSAGE_BYTES} bytes"])
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise ConfigError(
            [f"{MESSAGE}:{exc.lineno}:{exc.colno}: <root>: malformed JSON: {exc.msg}"]
        ) from None
    except (RecursionError, ValueError) as exc:  # ValueError: NaN/Infinity, long integers
        raise ConfigError([f"{MESSAGE}: <root>: {exc}"]) from None
    if not isinstance(data, dict):
        raise ConfigError([f"{MESSAGE}: <root>: expected a JSON object, got {_kind(data)}"])
    if _depth(data) > MAX_MESSAGE_DEPTH:
        raise ConfigError([f"{MESSAGE}: <root>: nested deeper than {MAX_MESSAGE_DEPTH} levels"])
    problems = []
    for key in data:
        if key not in MESSAGE_KEYS:
            close = difflib.get_close_matches(key, MESSAGE_KEYS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            problems.append(f"{MESSAGE}: {str(key)[:60]}: unknown key {excerpt(key)}{hint}")
    ident = data.get("id")
    if ident is not None and not (
        (isinstance(ident, int) and not isinstance(ident, bool) and abs(ident) < 2**53)
        or (isinstance(ident, str) and len(ident) <= MAX_ID_CHARS)
    ):
        problems.append(f"{MESSAGE}: id: expected an integer or a short text")
    if data.get("action", "render") not in ACTIONS:
        problems.append(
            f"{MESSAGE}: action: {excerpt(data['action'])} is not one of {', '.join(ACTIONS)}"
        )
    camera = data.get("camera")
    if camera is not None:
        if not isinstance(camera, dict):
            problems.append(f"{MESSAGE}: camera: expected a mapping, got {_kind(camera)}")
        else:
            problems += [
                f"{MESSAGE}: camera.{str(k)[:60]}: unknown key {excerpt(k)} "
                f"(allowed: {', '.join(CAMERA_KEYS)})"
                for k in camera
                if k not in CAMERA_KEYS
            ]
    if problems:
        raise ConfigError(problems)
    return data


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a number a config takes")


def _kind(value: Any) -> str:
    return {list: "a list", str: "a string", type(None): "null"}.get(
        type(value), type(value).__name__
    )


def _depth(value: Any) -> int:
    if isinstance(value, dict):
        return 1 + max(map(_depth, value.values()), default=0)
    if isinstance(value, list):
        return 1 + max(map(_depth, value), default=0)
    return 0


def origin_allowed(origin: str | None, hosts: Sequence[str]) -> bool:
    """Whether a websocket handshake's ``Origin`` is this server's own page (``hosts``
    are ``host:port`` names the server answers to). A client that sends no ``Origin`` is
    no browser page (browsers always send one), so it is let in."""
    if origin is None:
        return True
    return origin.lower() in {f"http://{h.lower()}" for h in hosts}


def allowed_hosts(host: str, port: int) -> tuple[str, ...]:
    """The ``Host`` header values this server answers to, on ``port``."""
    names = {host, "127.0.0.1", "localhost", "[::1]"} if _is_loopback(host) else {host}
    return tuple(sorted(f"{name}:{port}" for name in names))


def _is_loopback(host: str) -> bool:
    return host in ("127.0.0.1", "localhost", "::1", "[::1]") or host.startswith("127.")


# --------------------------------------------------------------------------- the studio


@dataclass
class LiveFrame:
    """One rendered live frame: the pose it shows, its files' contents and timings."""

    jpeg: bytes
    label: dict[str, Any]
    pose: dict[str, Any]
    seconds: dict[str, float]
    frame: Any
    config: config.JobConfig


@dataclass
class Request:
    """A validated message: the live config it makes and what it asks for."""

    ident: Any
    action: str
    job: config.JobConfig
    pose: dict[str, Any]
    camera: dict[str, Any]
    render: dict[str, Any]
    head: dict[str, Any] = dataclasses.field(default_factory=dict)


def starting_config(
    path: str | os.PathLike[str],
    resolution: tuple[int, int],
    output: str | None = None,
    variant: str | None = None,
) -> config.JobConfig:
    """The config a studio starts from, rendered at ``resolution``; ``output`` and
    ``variant`` replace the config's output root and backend when given."""
    overrides: dict[str, Any] = {"resolution": tuple(resolution)}
    if output:
        overrides["output"] = output
    if variant:
        overrides["variant"] = variant
    return config.load(path, overrides)


class Studio:
    """The starting config (``base``, as ``starting_config`` loads it), its rig and the
    renderers (one per lighting and mode, each built once): turns messages into live
    configs and those into frames and files.

    Rendering methods must all be called from one thread (``Worker``'s).
    """

    def __init__(self, base: config.JobConfig):
        from pipeline import jit
        from pipeline.face import hair, rig
        from pipeline.jobs import runner
        from pipeline.motion import timeline
        from pipeline.render import render as pipeline_render

        self.path = Path(base.source).resolve()
        self.base = base
        # Messages and saved configs write into the starting config's output root.
        self.overrides: dict[str, Any] = {"output": base.output.root}
        # The merged YAML of the starting config: each message is validated as this
        # config with the message's pose, camera and render keys written into it.
        self.data, self.marks = config.load_file(Path(base.source))
        expr_data = self.data.get("expression") or {}
        for key in ("from", "atlas", "envelopes"):
            if key in expr_data:
                raise ConfigError(
                    [
                        f"{self.base.where('expression', key)}: serve needs a keyframed "
                        f"expression (a saved pose could not override '{key}' by extends)"
                    ]
                )
        self.resolution = self.base.render.resolution
        self.variant = pipeline_render.select_variant(self.base.render.variant)
        self.bare, self.person = rig.build_person(self.base)
        self.rig = hair.groomed(self.bare, self.base.grooming, self.person)
        self._rigs: dict[Any, Any] = {self.base.grooming: self.rig}
        self.backend = jit.backend(prefer_cuda=self.variant.startswith("cuda"))
        self.job_dir = inside(Path(self.base.output.root), self.base.job)
        expr = runner.job_expression(self.base, self.rig)
        direct = timeline.factors(
            self.base.keyframes, self.rig.channel_names, self.base.n_frames, self.base.fps
        )
        self._frames = (expr, direct)
        self._renderers: dict[tuple, Any] = {}
        self._last_preview: tuple[str, LiveFrame] | None = None
        self._lock = threading.Lock()  # numbering of files in live/

    # ---- messages -> live configs

    @property
    def zones(self) -> tuple[str, ...]:
        return tuple(z.name for z in self.base.zones)

    def frame_pose(self, frame: int) -> dict[str, Any]:
        """The pose of the config's 1-based ``frame``: its AUs and direct channels."""
        expr, direct = self._frames
        i = frame - 1
        aus = {
            k: round(float(v), 6)
            for k, v in zip(expr.au_keys, expr.au_values[i], strict=True)
            if v > 0
        }
        channels = {
            name: round(float(direct[i, k]), 6)
            for k, name in enumerate(self.rig.channel_names)
            if direct[i, k] > 0
        }
        return {"aus": aus, "channels": channels}

    def request(self, message: dict[str, Any]) -> Request:
        """Validate a parsed message as part of a config; raises ``ConfigError``."""
        pose: dict[str, Any] = {k: copy.deepcopy(message[k]) for k in POSE_KEYS if k in message}
        problems = []
        if "frame" in message:
            frame = message["frame"]
            if isinstance(frame, bool) or not isinstance(frame, int):
                problems.append(f"{MESSAGE}: frame: expected an integer, got {_kind(frame)}")
            elif not 1 <= frame <= self.base.n_frames:
                problems.append(
                    f"{MESSAGE}: frame: {frame} is out of range [1, {self.base.n_frames}]"
                )
            elif "emotion" in pose:
                problems.append(f"{MESSAGE}: frame: give 'frame' or 'emotion', not both")
            else:
                start = self.frame_pose(frame)
                for key in ("aus", "channels"):
                    given = pose.get(key)
                    if given is None or isinstance(given, dict):
                        pose[key] = {**start[key], **_canonical(given or {}, key == "aus")}
        if problems:
            raise ConfigError(problems)
        for key in ("aus", "channels"):
            if pose.get(key) == {}:
                del pose[key]
        camera = dict(message.get("camera") or {})
        render = {k: message[k] for k in ("lighting", "mode") if k in message}
        render.update(resolution=list(self.resolution), spp=PREVIEW["spp"])
        render["denoise"] = PREVIEW["denoise"]
        head = {k: message[k] for k in HEAD_KEYS if k in message}
        job = self._validate(pose, camera, render, head)
        return Request(
            message.get("id"), message.get("action", "render"), job, pose, camera, render, head
        )

    def _validate(
        self,
        pose: dict[str, Any],
        camera: dict[str, Any],
        render: dict[str, Any],
        head: dict[str, Any] | None = None,
    ) -> config.JobConfig:
        data = copy.deepcopy(self.data)
        marks = dict(self.marks)
        here = (MESSAGE, 0, 0)
        expr = data.setdefault("expression", {})
        expr["poses"] = {**(expr.get("poses") or {}), LIVE_POSE: pose}
        expr["keyframes"] = [{"time": 0.0, "pose": LIVE_POSE}]
        data["timeline"] = {**(data.get("timeline") or {}), **self._one_frame()}
        data["camera"] = {**(data.get("camera") or {}), **camera}
        data["render"] = {**(data.get("render") or {}), **render}
        if head:
            data["head"] = {**(data.get("head") or {}), **head}
            for key in head:
                marks[("head", key)] = here
        for path in key_paths(pose, ("expression", "poses", LIVE_POSE)):
            marks[path] = here
        for path in key_paths(camera, ("camera",)) + key_paths(render, ("render",)):
            marks[path] = here
        marks[("expression", "keyframes")] = here
        try:
            return config.validate(data, marks, str(self.path), self.path.parent, self.overrides)
        except ConfigError as exc:
            raise ConfigError([_message_problem(p) for p in exc.problems]) from None

    def _one_frame(self) -> dict[str, Any]:
        timeline = self.data.get("timeline") or {}
        return {"duration": 0.0} if "duration" in timeline else {"frames": 1}

    # ---- rendering

    def rig_for(self, job: config.JobConfig) -> Any:
        """The person with the job's strand hair (grown the first time it is asked for)."""
        from pipeline.face import hair

        if job.grooming in self._rigs:
            self._rigs[job.grooming] = self._rigs.pop(job.grooming)  # most recently used last
        else:
            while len(self._rigs) >= MAX_GROOMS:
                self._rigs.pop(next(iter(self._rigs)))
            self._rigs[job.grooming] = hair.groomed(self.bare, job.grooming, self.person)
        return self._rigs[job.grooming]

    def renderer(self, job: config.JobConfig) -> Any:
        """The renderer for the job's lighting, mode and groom, built the first time it is
        asked for; poses, camera and AUs change per frame without a scene rebuild."""
        from pipeline.render import render

        key = (job.render.lighting, job.render.mode, job.grooming)
        if key in self._renderers:
            self._renderers[key] = self._renderers.pop(key)  # most recently used last
        else:
            while len(self._renderers) >= MAX_SCENES:  # each holds its textures and BVH
                self._renderers.pop(next(iter(self._renderers)))
            started = time.perf_counter()
            self._renderers[key] = render.Renderer(
                self.rig_for(job), job.camera, job.render, self.variant
            )
            LOG.info(
                f"serve: scene for {key[0]} / {key[1]} built in "
                f"{time.perf_counter() - started:.1f} s"
            )
        return self._renderers[key]

    def render(self, request: Request, stage: Stage) -> LiveFrame:
        """Pose and render the request's frame at ``stage``'s sampling."""
        from pipeline.jobs import runner
        from pipeline.outputs import labels
        from pipeline.render import camera

        started = time.perf_counter()
        job = request.job
        the_rig = self.rig_for(job)
        expr = runner.job_expression(job, the_rig)
        if job.camera.fit_face is not None:  # as the runner aims it
            face = the_rig.skin.positions[labels.landmark_sets(the_rig.landmarks).get("ibug68", [])]
            job = dataclasses.replace(
                job, camera=camera.fit_face(job.camera, face, job.render.resolution)
            )
        key = _frame_key(job, expr, stage)
        if self._last_preview is not None and self._last_preview[0] == key:
            return dataclasses.replace(self._last_preview[1], pose=request.pose)
        posed = runner.pose_frames(the_rig, expr.factors[:1], self.backend)
        posed_s = time.perf_counter() - started
        renderer = self.renderer(job)
        renderer.spp, renderer.denoise = stage.spp, stage.denoise
        aus = dict(zip(expr.au_keys, map(float, expr.au_values[0]), strict=True))
        parts = {name: part[0] for name, part in posed.parts.items()}
        frame_camera = camera.at_frame(job.camera, 0, 1)
        frame = renderer.render_passes(posed.skin[0], frame_camera, parts, aus=aus).finish()
        label = labels.frame_label(
            labels.LabelInput(
                index=0,
                time=0.0,
                au_keys=expr.au_keys,
                au_values=expr.au_values[0],
                emotion=expr.emotions[0],
                mapping=job.mapping,
                camera=camera.build(frame_camera, job.render.resolution),
                pose=posed.skin[0],
                landmarks=the_rig.landmarks,
                depth=frame.depth,
            )
        )
        jpeg = writers.jpg_bytes(frame.composited(job.render.background), job.output.jpg_quality)
        seconds = {"pose": posed_s, **frame.timings, "total": time.perf_counter() - started}
        live = LiveFrame(jpeg, label, request.pose, seconds, frame, job)
        if stage.name == "preview":
            self._last_preview = (key, live)
        return live

    # ---- files

    def live_dir(self) -> Path:
        return inside(self.job_dir, "live")

    def _next_name(self) -> str:
        """``<job>-live-NNNN``, the first number no file in ``live/`` uses yet."""
        stem = f"{self.base.job[: config.MAX_NAME_CHARS - 10]}-live-"
        folder = self.live_dir()
        used = {
            int(m[1])
            for p in (folder.iterdir() if folder.is_dir() else ())
            if (m := re.match(re.escape(stem) + r"(\d{4})\.", p.name))
        }
        number = next(n for n in itertools.count(1) if n not in used)
        return f"{stem}{number:04d}"

    def snapshot(self, request: Request) -> dict[str, str]:
        """Write the request's refined frame as JPG + EXR + label JSON under ``live/``;
        returns the files relative to the job's folder."""
        live = self.render(request, STAGES[-1])
        with self._lock:
            name = self._next_name()
            files = {ext: f"live/{name}.{ext}" for ext in ("jpg", "exr", "json")}
            frame, job = live.frame, live.config
            write_bytes(inside(self.job_dir, files["jpg"]), live.jpeg)
            channels = writers.exr_channels(
                frame.rgba, frame.albedo, frame.normal, frame.depth, job.output.exr_half, {}
            )
            writers.write_exr(inside(self.job_dir, files["exr"]), channels)
            label = {**live.label, "pose": request.pose, "source": str(self.path)}
            write_json(inside(self.job_dir, files["json"]), label)
        return files

    def save_yaml(self, request: Request) -> tuple[Path, str]:
        """Write a config that extends the starting one and renders the request's frame
        (at the refined stage's settings) with ``run-pipeline``; checked by the CLI's
        validator before it is reported. Returns its path and text."""
        with self._lock:
            name = self._next_name()
            path = inside(self.live_dir(), f"{name}.yaml")
            text = self.yaml_text(request, name, path.parent)
            write_bytes(path, text.encode())
        try:
            config.load(path, self.overrides)
        except ConfigError as exc:  # a bug here, never the user's: keep no broken file
            path.unlink(missing_ok=True)
            raise OutputError(f"the saved config does not validate: {exc}") from None
        return path, text

    def yaml_text(self, request: Request, job: str, folder: Path) -> str:
        """The saved config's text for a request, as written into ``folder``."""
        data: dict[str, Any] = {
            "extends": os.path.relpath(self.path, folder),
            "job": job,
            "expression": {
                "poses": {LIVE_POSE: request.pose},
                "keyframes": [{"time": 0.0, "pose": LIVE_POSE}],
            },
            "timeline": self._one_frame(),
        }
        if request.camera:
            data["camera"] = request.camera
        if request.head:
            data["head"] = request.head
        data["render"] = request.render
        header = (
            f"# Saved by run-pipeline serve from {self.path.name}: one frame, the pose and\n"
            f"# view shown live. Render it with: run-pipeline {folder / (job + '.yaml')}\n"
        )
        return header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)

    def info(self) -> dict[str, Any]:
        """What the page needs to build its controls."""
        cam = config.CAMERA.fields or {}
        return {
            "job": self.base.job,
            "source": str(self.path),
            "resolution": list(self.resolution),
            "frames": self.base.n_frames,
            "fps": self.base.fps,
            "mapping": self.base.mapping,
            "regions": list(facs.REGIONS),
            "aus": [
                {
                    "number": au.number,
                    "name": au.name,
                    "region": au.region,
                    "lateral": au.is_lateral,
                    "needs_side": au.needs_side,
                }
                for au in facs.ACTION_UNITS.values()
            ],
            "emotions": list(facs.EMOTIONS),
            "zones": list(self.zones),
            "seed_keys": dict(zip(SEED_KEYS, self.zones, strict=False)),
            "lighting": list(config.LIGHTING),
            "modes": list(config.MODES),
            "camera": {
                "yaw": self.base.camera.yaw,
                "pitch": self.base.camera.pitch,
                "distance": self.base.camera.distance,
                "ranges": {k: [cam[k].lo, cam[k].hi] for k in ("yaw", "pitch", "distance")},
            },
            "render": {"lighting": self.base.render.lighting, "mode": self.base.render.mode},
            "head": {
                "hair": self.base.grooming.hair,
                "beard": self.base.grooming.beard,
                "hair_styles": ["none", *SCALP_STYLES],
                "beard_styles": ["none", *BEARD_STYLES],
            },
            "stages": [dataclasses.asdict(s) for s in STAGES],
        }


def _canonical(values: Any, aus: bool) -> Any:
    """AU keys as the catalogue writes them (``12`` -> ``AU12``), so that a message's
    ``12`` replaces a frame's ``AU12``; keys that do not parse stay for the validator."""
    if not aus or not isinstance(values, dict):
        return values
    out = {}
    for key, value in values.items():
        try:
            out[str(facs.parse_au(key))] = value
        except (ValueError, TypeError):
            out[key] = value
    return out


_MESSAGE_PREFIXES = (
    (f"expression.poses.{LIVE_POSE}.", ""),
    (f"expression.poses.{LIVE_POSE}", "<root>"),
    ("render.", ""),
)


def _message_problem(problem: str) -> str:
    """A live config's problem as the message's: ``message: aus.99: ...``."""
    head = f"{MESSAGE}:0:0: "
    if not problem.startswith(head):
        return problem  # the starting config's own (it was valid alone: an interaction)
    rest = problem[len(head) :]
    for config_prefix, message_prefix in _MESSAGE_PREFIXES:
        if rest.startswith(config_prefix):
            rest = message_prefix + rest[len(config_prefix) :]
            break
    return f"{MESSAGE}: {rest}"


def _frame_key(job: config.JobConfig, expr: Any, stage: Stage) -> str:
    """What decides a frame's pixels, to reuse a refined frame for a snapshot."""
    return repr(
        (
            stage,
            job.camera,
            job.render,
            job.grooming,
            expr.au_keys,
            expr.au_values.tobytes(),
            expr.factors.tobytes(),
            expr.emotions,
        )
    )


# --------------------------------------------------------------------------- the worker


Reply = Callable[[dict[str, Any]], None]


class Worker:
    """The one thread that renders. Per client it keeps only the newest render request
    (an older one not started yet is dropped); snapshots and saves queue in order."""

    def __init__(self, studio: Studio):
        self.studio = studio
        self._cond = threading.Condition()
        self._latest: dict[int, tuple[int, Request, Reply]] = {}
        self._ordered: deque[tuple[Request, Reply]] = deque()
        self._count = itertools.count()
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name="mimika-render", daemon=True)
        self.cancelled = 0

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify_all()
        self._thread.join(timeout=30)

    def submit(self, client: int, request: Request, reply: Reply) -> None:
        with self._cond:
            if request.action == "render":
                if client in self._latest:
                    self.cancelled += 1
                self._latest[client] = (next(self._count), request, reply)
            else:
                self._ordered.append((request, reply))
            self._cond.notify()

    def forget(self, client: int) -> None:
        """Drop a closed connection's pending render."""
        with self._cond:
            self._latest.pop(client, None)

    def _newer(self, client: int) -> bool:
        with self._cond:
            return client in self._latest

    def _run(self) -> None:
        while True:
            with self._cond:
                while not (self._stopped or self._latest or self._ordered):
                    self._cond.wait()
                if self._stopped:
                    return
                if self._ordered:
                    request, reply = self._ordered.popleft()
                    client = None
                else:
                    client = min(self._latest, key=lambda c: self._latest[c][0])
                    _, request, reply = self._latest.pop(client)
            try:
                if client is None:
                    reply(self._act(request))
                    continue
                for stage in STAGES:
                    live = self.studio.render(request, stage)
                    if self._newer(client):  # stale before it is sent
                        self.cancelled += 1
                        break
                    reply(frame_reply(request, stage, live))
            except MimikaError as exc:
                reply({"type": "error", "id": request.ident, "errors": [str(exc)]})
            except Exception as exc:  # a bug must not kill the render thread
                LOG.exception("serve: rendering failed")
                reply({"type": "error", "id": request.ident, "errors": [f"internal: {exc}"]})

    def _act(self, request: Request) -> dict[str, Any]:
        if request.action == "snapshot":
            files = self.studio.snapshot(request)
            return {
                "type": "saved",
                "id": request.ident,
                "files": files,
                "folder": str(self.studio.job_dir),
            }
        path, text = self.studio.save_yaml(request)
        return {"type": "yaml", "id": request.ident, "path": str(path), "text": text}


def frame_reply(request: Request, stage: Stage, live: LiveFrame) -> dict[str, Any]:
    """The JSON reply carrying one rendered frame."""
    return {
        "type": "frame",
        "id": request.ident,
        "stage": stage.name,
        "jpeg": base64.b64encode(live.jpeg).decode("ascii"),
        "label": live.label,
        "pose": live.pose,
        "seconds": {k: round(v, 4) for k, v in live.seconds.items()},
    }


# --------------------------------------------------------------------------- the web app


def make_app(studio: Studio, worker: Worker, hosts: Callable[[], Sequence[str]]) -> Any:
    """The aiohttp application: ``/`` (the page), ``/static/<file>``, ``/api/info`` and
    ``/ws``. ``hosts`` gives the ``host:port`` names the server answers to."""
    from aiohttp import WSMsgType, web

    @web.middleware
    async def only_own_host(request: web.Request, handler: Any) -> web.StreamResponse:
        if request.headers.get("Host", "").lower() not in {h.lower() for h in hosts()}:
            return web.Response(status=403, text="unknown Host\n")
        response = await handler(request)
        if not response.prepared:  # a websocket's headers are already sent
            response.headers.setdefault("Cache-Control", "no-store")
        return response

    async def page(request: web.Request) -> web.StreamResponse:
        return _static("index.html")

    async def static(request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        if name not in WEB_FILES:  # a fixed list: no path from the request reaches the disk
            raise web.HTTPNotFound()
        return _static(name)

    def _static(name: str) -> web.StreamResponse:
        return web.Response(body=(WEB / name).read_bytes(), content_type=WEB_FILES[name])

    async def info(request: web.Request) -> web.StreamResponse:
        return web.json_response(studio.info())

    clients = itertools.count(1)

    async def socket(request: web.Request) -> web.StreamResponse:
        if not origin_allowed(request.headers.get("Origin"), hosts()):
            return web.Response(status=403, text="websocket from another origin refused\n")
        ws = web.WebSocketResponse(max_msg_size=4 * MAX_MESSAGE_BYTES, heartbeat=30)
        await ws.prepare(request)
        client = next(clients)
        loop = asyncio.get_running_loop()
        outbox: asyncio.Queue[dict[str, Any]] = asyncio.Queue()

        def reply(message: dict[str, Any]) -> None:  # called on the render thread
            loop.call_soon_threadsafe(outbox.put_nowait, message)

        async def send() -> None:
            while True:
                message = await outbox.get()
                if ws.closed:
                    return
                await ws.send_str(json.dumps(message))

        sender = asyncio.create_task(send())
        try:
            async for message in ws:
                if message.type not in (WSMsgType.TEXT, WSMsgType.BINARY):
                    continue
                ident = None
                try:
                    parsed = parse_message(message.data)
                    ident = parsed.get("id")
                    worker.submit(client, studio.request(parsed), reply)
                except ConfigError as exc:
                    reply({"type": "error", "id": ident, "errors": exc.problems})
                except Exception as exc:  # never let one message end the server
                    LOG.exception("serve: a message failed")
                    reply({"type": "error", "id": ident, "errors": [f"internal: {exc}"]})
        finally:
            worker.forget(client)
            await asyncio.sleep(0)
            sender.cancel()
        return ws

    app = web.Application(middlewares=[only_own_host], client_max_size=MAX_MESSAGE_BYTES)
    app.router.add_get("/", page)
    app.router.add_get("/static/{name}", static)
    app.router.add_get("/api/info", info)
    app.router.add_get("/ws", socket)
    return app


async def serve(studio: Studio, host: str, port: int, ready: Callable[[str], None]) -> None:
    """Run the app on ``host:port`` (0: any free port) until cancelled; ``ready`` gets
    the page's URL once it listens."""
    from aiohttp import web

    worker = Worker(studio)
    bound: list[str] = []
    app = make_app(studio, worker, lambda: bound)
    runner = web.AppRunner(app, access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, host, port)
    await site.start()
    actual = runner.addresses[0][1]
    bound.extend(allowed_hosts(host, actual))
    worker.start()
    shown = f"[{host}]" if ":" in host else host
    ready(f"http://{shown}:{actual}/")
    try:
        await asyncio.Event().wait()
    finally:
        worker.stop()
        await runner.cleanup()


def warm_up(studio: Studio) -> None:
    """Render a moved and the neutral face at every stage, so that the kernels (wrinkle
    maps included) are compiled before the first visitor waits on them."""
    for message in ({"aus": {"12": 0.5}}, {}):
        for stage in STAGES:
            studio.render(studio.request(message), stage)


def main(
    config_path: str,
    *,
    host: str,
    port: int,
    resolution: tuple[int, int],
    output: str | None = None,
    variant: str | None = None,
    debug: bool = False,
) -> int:
    """``run-pipeline serve``: serve ``config_path`` on ``host:port`` until Ctrl-C;
    returns the exit code (``console.exit_status``'s)."""
    from pipeline import jit

    try:
        import aiohttp  # noqa: F401
    except ImportError:
        say("serve needs aiohttp: pip install 'mimika[serve]'")
        return 1
    jit.prepare_llvm()
    route_log(debug)
    base = None
    try:
        started = time.perf_counter()
        base = starting_config(config_path, resolution, output, variant)
        studio = Studio(base)
        jit.route_mitsuba_log(debug=debug)
        warm_up(studio)
        LOG.info(
            f"serve: {studio.base.job} ready in {time.perf_counter() - started:.1f} s "
            f"({studio.variant}); files go to {studio.live_dir()}"
        )
        asyncio.run(serve(studio, host, port, lambda url: say(f"serving {url} (Ctrl-C stops)")))
    except KeyboardInterrupt:  # how the server is stopped
        return 0
    except OSError as exc:  # the port is taken, say
        if debug:
            raise
        say(f"serve: {exc}")
        return 1
    except Exception as exc:
        return exit_status(exc, debug, base.files if base is not None else ())
    return 0
