"""Expression benchmark: every AU at E and every emotion apex, measured by dlib on the renders.

A plain script (not part of the test run). In one process it builds the rig of
``configs/examples/au_atlas.yaml`` (``base.yaml``'s head, zones and muscles) and one
``render.Renderer``, poses each facial AU of the catalogue at intensity 1.0 (E) and
each emotion's apex (frame 11, t = 1.0 s, of ``configs/<emotion>.yaml``), renders
them at camera yaws 0, +-15, +-30 deg, and finds dlib's 68 iBUG landmarks on the
rendered pixels (``face_recognition_models``' predictor; never the rig's own labels).
Each emotion config is rendered under each ``--mapping`` (default both): a child config
that ``extends`` it sets ``expression.mapping``, so its poses and channels are its own.

Per AU it reports the landmark displacement from neutral in the AU's FACS direction
as a percentage of the neutral inter-ocular distance (outer eye corners 36-45), and
for the lid AUs the change of the eye aperture as a percentage of neutral. Targets:
at least 5 % IOD for AUs 1, 2, 4, 10, 12, 15, 16, 17, 20, 25, 26, 27 and at least
40 % aperture change for 5, 6, 7, 41-45. A verdict uses the median over the yaws
(one missed landmark fit does not decide it); the minimum is printed too. Other
AUs get their measure without a target.

dlib's 68-point model places the lid points of a closed or narrowed eye barely closer
than open ones (a fully closed AU 43 reads about -10 %), so every AU pose is also measured
by a second external detector, MediaPipe Face Mesh (478 points with refined lids, its
model inside its wheel; ``bash benchmarks/setup_mediapipe.sh`` once), through
``MP_IBUG68``: its points that correspond to the 68. The lid AUs' verdict is
MediaPipe's aperture (it reads a closed AU 43 as -63 to -78 %); the other AUs keep
dlib's verdict and show MediaPipe's beside it. Without ``.venv-mediapipe`` the lids
fall back to dlib and the MediaPipe columns stay empty. A third lid measure needs no
detector: the change of the sclera area inside the neutral eye boxes, from the
render's albedo pass (bright, grey albedo; no highlights).

dlib's predictor refines a face box; every pose of one yaw uses the box dlib's HOG
detector found on that yaw's neutral render, so box jitter between renders does not
count as motion (the camera and head do not move), and the points are the mean over 27
slightly shifted and scaled copies of that box. Renders are denoised by default. The
noise floor (neutral rendered with another sampler seed, measured like a pose) is
reported: about 1 % IOD and 2 % aperture this way, against up to 6 % IOD and 18 %
aperture from one prediction on a 16-spp render. Whether HOG also finds a face in each
render is recorded.

Usage::

    nice .venv/bin/python benchmarks/bench_expressions.py [--aus 4,7] [--yaws 0]
        [--resolution 256] [--spp 16] [--no-denoise] [--mapping thesis|emfacs|both]
        [--out DIR] [--overlays]
    nice .venv/bin/python benchmarks/bench_expressions.py --emotions --out DIR

Writes ``benchmarks/results/bench_expressions.json`` (``--json`` elsewhere) and, for
the surface AUs (6, 9, 11, 14, 18, 22, 23, 24, 28), ``<out>/crop_AU<n>.png``: the
region at neutral, at E, and their difference x4, at yaw 0, and all of them on one
sheet, ``<out>/surface_crops.jpg``. ``--emotions`` renders
only the apexes and writes ``<out>/<mapping>_<emotion>_yaw<+yy>.jpg`` (for a judge;
the issue's protocol is ``--emotions --spp 36 --no-denoise --seed 0`` and seeds 1, 2).
Needs the ``bench`` extra (``pip install -e '.[bench]'``). Exit status 1 if an AU
misses its target by its verdict's detector (dlib; MediaPipe for the lids).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import files, jit  # noqa: E402

jit.prepare_llvm()

from pipeline import config  # noqa: E402
from pipeline.face import rig  # noqa: E402
from pipeline.jobs import runner  # noqa: E402
from pipeline.motion import facs  # noqa: E402
from pipeline.outputs import labels, media, writers  # noqa: E402
from pipeline.render import camera, render  # noqa: E402

YAWS = (-30.0, -15.0, 0.0, 15.0, 30.0)
APEX_TIME = 1.0
"""The emotion configs hold their apex from t = 1.0 s (frame 11 at 10 fps)."""
RIG_CONFIG = ROOT / "configs" / "examples" / "au_atlas.yaml"
RESULTS = ROOT / "benchmarks" / "results" / "bench_expressions.json"
PREDICTOR = "shape_predictor_68_face_landmarks.dat"
"""dlib's iBUG 68-point model, as face_recognition_models ships it."""
MEDIAPIPE_PYTHON = ROOT / ".venv-mediapipe" / "bin" / "python"
"""The interpreter of ``benchmarks/setup_mediapipe.sh``'s virtualenv."""
MEDIAPIPE_SCRIPT = ROOT / "benchmarks" / "landmarks_mediapipe.py"

IOD_TARGET = 5.0
"""% of the inter-ocular distance: about 3 mm on an adult face."""
APERTURE_TARGET = 40.0
"""% of the neutral eye aperture."""
SURFACE_AUS = (6, 9, 11, 14, 18, 22, 23, 24, 28)
"""AUs that act mostly on the skin surface: they get neutral-vs-E crops."""

# iBUG 68 indices. "R" is the subject's right (image left at yaw 0).
INNER_BROW = (21, 22)
OUTER_BROW = (17, 18, 25, 26)
BROWS = tuple(range(17, 27))
BROW_PAIRS = ((21, 22), (20, 23))
UPPER_LIP = (50, 51, 52)
LOWER_LIP = (56, 57, 58)
CHIN = (7, 8, 9)
CORNERS = (48, 54)
NOSTRILS = (31, 32, 33, 34, 35)
INNER_LIP_PAIRS = ((61, 67), (62, 66), (63, 65))
LID_PAIRS = {"R": ((37, 41), (38, 40)), "L": ((43, 47), (44, 46))}
REGIONS = {  # landmarks whose box (plus a margin) is a surface AU's crop
    "eye_cheek": (1, 15, 17, 26, 29, 36, 45),
    "nose": (21, 22, 31, 35, 36, 45, 50),
    "nasolabial": (2, 14, 29, 48, 54, 57),
    "mouth": (4, 12, 33, 57, 48, 54),
}
CROP_REGION = {
    6: "eye_cheek",
    9: "nose",
    11: "nasolabial",
    14: "mouth",
    18: "mouth",
    22: "mouth",
    23: "mouth",
    24: "mouth",
    28: "mouth",
}


# --------------------------------------------------------------------------- measures


def _up(d: np.ndarray, idx) -> float:
    return float(-d[list(idx), 1].mean())


def _out(d: np.ndarray, pairs) -> float:
    """Mean outward motion of (image-left, image-right) point pairs."""
    return float(np.mean([0.5 * (-d[a, 0] + d[b, 0]) for a, b in pairs]))


def _quadrant(a: float, b: float) -> float:
    """Size of a motion that FACS describes by two directions (down *and* together):
    the length of its components that point the right way."""
    return math.hypot(max(a, 0.0), max(b, 0.0))


def aperture(p: np.ndarray, sides: str = "RL") -> float:
    """Mean vertical lid opening (pixels) over the eyes in ``sides``."""
    return float(np.mean([np.linalg.norm(p[a] - p[b]) for s in sides for a, b in LID_PAIRS[s]]))


def eye_box(p: np.ndarray, side: str) -> tuple[slice, slice]:
    """Pixel rows and columns around one eye's six points (wide enough for a lid that
    opens to twice its neutral aperture)."""
    pts = p[36:42] if side == "R" else p[42:48]
    lo, hi = pts.min(0), pts.max(0)
    w, h = hi - lo
    return (
        slice(max(0, int(lo[1] - 0.8 * h)), int(hi[1] + 0.8 * h) + 1),
        slice(max(0, int(lo[0] - 0.15 * w)), int(hi[0] + 0.15 * w) + 1),
    )


def _gap(p: np.ndarray, pairs) -> float:
    return float(np.mean([np.linalg.norm(p[a] - p[b]) for a, b in pairs]))


@dataclasses.dataclass(frozen=True)
class Measure:
    """How one AU is measured: ``fn(neutral, posed, displacement, iod)`` -> (value, parts)."""

    what: str
    unit: str  # "iod" or "aperture"
    target: float | None
    fn: Callable[[np.ndarray, np.ndarray, np.ndarray, float], tuple[float, dict]]
    sign: int = 1  # aperture measures: +1 opening, -1 closing is the FACS way
    sides: str = "RL"  # aperture measures: the eyes it looks at


def _iod(what, target, fn) -> Measure:
    def measure(p0, p, d, iod):
        value, parts = fn(p0, p, d)
        return 100.0 * value / iod, {k: 100.0 * v / iod for k, v in parts.items()}

    return Measure(what, "iod", target, measure)


def _aperture(what, target, sign, sides="RL") -> Measure:
    def measure(p0, p, d, iod):
        a0 = aperture(p0, sides)
        change = 100.0 * (aperture(p, sides) - a0) / a0
        return sign * change, {"aperture_change": change}

    return Measure(what, "aperture", target, measure, sign, sides)


def _single(fn):
    return lambda p0, p, d: (fn(p0, p, d), {})


def _brow_lowerer(p0, p, d):
    down, together = -_up(d, BROWS[2:8]), -_out(d, BROW_PAIRS)
    return _quadrant(down, together), {"down": down, "together": together}


def _corner_puller(p0, p, d):
    up, out = _up(d, CORNERS), _out(d, [CORNERS])
    return _quadrant(up, out), {"up": up, "out": out}


def _chin_raiser(p0, p, d):
    lip, chin = _up(d, LOWER_LIP), _up(d, CHIN)
    return 0.5 * (lip + chin), {"lower_lip_up": lip, "chin_up": chin}


def _lip_height(p0, p, d):
    return _gap(p0, [(51, 57)]) - _gap(p, [(51, 57)]), {}


MEASURES: dict[int, Measure] = {
    1: _iod("inner brow up (21, 22)", IOD_TARGET, _single(lambda p0, p, d: _up(d, INNER_BROW))),
    2: _iod(
        "outer brow up (17, 18, 25, 26)", IOD_TARGET, _single(lambda p0, p, d: _up(d, OUTER_BROW))
    ),
    4: _iod("brows down and together (19-24; 20-23, 21-22)", IOD_TARGET, _brow_lowerer),
    5: _aperture("eye aperture up", APERTURE_TARGET, +1),
    6: _aperture("eye aperture down (cheek pushes the lower lid)", APERTURE_TARGET, -1),
    7: _aperture("eye aperture down (lower lid up)", APERTURE_TARGET, -1),
    9: _iod("nostrils up (31-35)", None, _single(lambda p0, p, d: _up(d, NOSTRILS))),
    10: _iod("upper lip up (50-52)", IOD_TARGET, _single(lambda p0, p, d: _up(d, UPPER_LIP))),
    11: _iod("upper lip up (50-52)", None, _single(lambda p0, p, d: _up(d, UPPER_LIP))),
    12: _iod("corners up and out (48, 54)", IOD_TARGET, _corner_puller),
    13: _iod("corners up and out (48, 54)", None, _corner_puller),
    14: _iod("corners out (48, 54)", None, _single(lambda p0, p, d: _out(d, [CORNERS]))),
    15: _iod("corners down (48, 54)", IOD_TARGET, _single(lambda p0, p, d: -_up(d, CORNERS))),
    16: _iod("lower lip down (56-58)", IOD_TARGET, _single(lambda p0, p, d: -_up(d, LOWER_LIP))),
    17: _iod("lower lip and chin up (56-58, 7-9)", IOD_TARGET, _chin_raiser),
    18: _iod("mouth narrower (48, 54 in)", None, _single(lambda p0, p, d: -_out(d, [CORNERS]))),
    20: _iod("corners out (48, 54)", IOD_TARGET, _single(lambda p0, p, d: _out(d, [CORNERS]))),
    22: _iod("mouth narrower (48, 54 in)", None, _single(lambda p0, p, d: -_out(d, [CORNERS]))),
    23: _iod("mouth narrower (48, 54 in)", None, _single(lambda p0, p, d: -_out(d, [CORNERS]))),
    24: _iod("lips thinner (51-57 shorter)", None, _lip_height),
    25: _iod(
        "lips apart (61-67, 62-66, 63-65)",
        IOD_TARGET,
        _single(lambda p0, p, d: _gap(p, INNER_LIP_PAIRS) - _gap(p0, INNER_LIP_PAIRS)),
    ),
    26: _iod("jaw down (chin 7-9)", IOD_TARGET, _single(lambda p0, p, d: -_up(d, CHIN))),
    27: _iod("jaw down (chin 7-9)", IOD_TARGET, _single(lambda p0, p, d: -_up(d, CHIN))),
    28: _iod("lips thinner (51-57 shorter)", None, _lip_height),
    41: _aperture("eye aperture down", APERTURE_TARGET, -1),
    42: _aperture("eye aperture down", APERTURE_TARGET, -1),
    43: _aperture("eye aperture down", APERTURE_TARGET, -1),
    44: _aperture("eye aperture down", APERTURE_TARGET, -1),
    45: _aperture("eye aperture down", APERTURE_TARGET, -1),
    46: _aperture("left eye aperture down (L46)", None, -1, sides="L"),
}
"""FACS direction of each facial AU, as a landmark measure (positive = the FACS way)."""

EMOTION_MEASURES = {  # the same measures, applied to an apex, to see what it does
    "inner_brow_up": (1, None),
    "outer_brow_up": (2, None),
    "brows_down": (4, "down"),
    "brows_together": (4, "together"),
    "aperture_%": (5, None),
    "corners_up": (12, "up"),
    "corners_out": (12, "out"),
    "upper_lip_up": (10, None),
    "lips_apart": (25, None),
    "jaw_down": (26, None),
}


def face_aus() -> list[facs.AUKey]:
    """Every AU of the catalogue that moves the face (not head or gaze), as atlas keys."""
    return [
        facs.AUKey(n, "L" if facs.ACTION_UNITS[n].needs_side else None)
        for n in facs.AU_NUMBERS
        if facs.ACTION_UNITS[n].region not in ("head", "eyes")
    ]


# --------------------------------------------------------------------------- rendering


SCLERA_MIN_ALBEDO = 0.35
SCLERA_MAX_SATURATION = 0.25
"""Sclera in the albedo pass: bright and nearly grey (skin albedo is about (0.62, 0.32,
0.22), saturation 0.65; brows and lashes are dark). Albedo has no highlights, so lid
skin in a specular light never counts as sclera."""


@dataclasses.dataclass(frozen=True)
class Shot:
    """One render: sRGB pixels, and where it shows sclera (from its albedo pass)."""

    rgb: np.ndarray  # (H, W, 3) uint8
    sclera: np.ndarray  # (H, W) bool


def sclera_mask(frame) -> np.ndarray:
    """Pixels of a ``render.Frame`` whose albedo is the sclera's (``SCLERA_*``)."""
    albedo = frame.albedo / np.maximum(frame.rgba[..., 3:4], 1e-4)  # AOVs average misses in
    top, bottom = albedo.max(axis=2), albedo.min(axis=2)
    saturation = (top - bottom) / np.maximum(top, 1e-6)
    return (top > SCLERA_MIN_ALBEDO) & (saturation < SCLERA_MAX_SATURATION)


class Stage:
    """The pipeline's own stages for one rig: config -> rig -> deform -> Renderer, built once."""

    def __init__(self, cfg: config.JobConfig):
        self.cfg = cfg
        self.rig = rig.build(cfg)
        self.camera = cfg.camera
        if cfg.camera.fit_face is not None:  # as runner.run does
            ibug = labels.landmark_sets(self.rig.landmarks).get("ibug68", [])
            face = self.rig.skin.positions[ibug]
            self.camera = camera.fit_face(cfg.camera, face, cfg.render.resolution)
        self.variant = render.select_variant(cfg.render.variant)
        self.backend = jit.backend(prefer_cuda=self.variant.startswith("cuda"))
        self.renderer = render.Renderer(self.rig, self.camera, cfg.render, self.variant)

    def images(self, factors: np.ndarray, aus: list[dict[str, float]], yaws) -> list[list[Shot]]:
        """Renders ``[pose][yaw]`` of ``(T, K)`` factors with their AU intensities ``aus``
        (which drive the wrinkle maps)."""
        posed = runner.pose_frames(self.rig, factors, self.backend)
        out = []
        for t in range(len(factors)):
            parts = {name: part[t] for name, part in posed.parts.items()}
            row = []
            for yaw in yaws:
                cam = dataclasses.replace(self.camera, yaw=float(yaw))
                frame = self.renderer.frame(posed.skin[t], cam, parts, aus=aus[t])
                rgb = writers.display_from_linear(frame.composited(self.cfg.render.background))
                row.append(Shot(rgb, sclera_mask(frame)))
            out.append(row)
        return out


def load_config(path: Path, overrides: dict, mapping: str | None = None) -> config.JobConfig:
    """A job config; ``mapping`` replaces its emotion mapping (through a child config that
    ``extends`` it, so everything else is the file's own)."""
    if mapping is None:
        return config.load(path, overrides)
    with tempfile.TemporaryDirectory() as tmp:
        child = Path(tmp) / f"{path.stem}_{mapping}.yaml"
        child.write_text(f"extends: {path.resolve()}\nexpression: {{mapping: {mapping}}}\n")
        return config.load(child, overrides)


def with_render(cfg: config.JobConfig, denoise: bool, seed: int | None) -> config.JobConfig:
    """The job with its renders denoised or not, and with sampler ``seed`` (None: its own)."""
    seed = cfg.render.seed if seed is None else seed
    return dataclasses.replace(
        cfg, render=dataclasses.replace(cfg.render, denoise=denoise, seed=seed)
    )


def apex_pose(cfg: config.JobConfig, the_rig: rig.Rig) -> tuple[np.ndarray, dict[str, float]]:
    """``(K,)`` factors and the AU intensities of the config's frame at ``APEX_TIME``."""
    expr = runner.job_expression(cfg, the_rig)
    frame = min(round(APEX_TIME * cfg.fps), cfg.n_frames - 1)
    return expr.factors[frame], dict(
        zip(expr.au_keys, map(float, expr.au_values[frame]), strict=True)
    )


def same_rig(a: config.JobConfig, b: config.JobConfig) -> bool:
    """Whether two jobs build the same rig (same asset, zones and mechanisms)."""
    return (a.asset, a.zones, a.mechanisms) == (b.asset, b.zones, b.mechanisms)


# --------------------------------------------------------------------------- landmarks


BOX_JITTER = {"shift": (-0.03, 0.0, 0.03), "scale": (0.97, 1.0, 1.03)}
"""Box perturbations whose predictions ``Detector.landmarks`` averages (fractions of the
box's half size)."""


def face_models() -> Path:
    """The model folder of ``face_recognition_models`` (exits without the bench extra)."""
    import importlib.util

    # face_recognition_models' __init__ imports pkg_resources, which setuptools >= 81 no
    # longer has: find its model files without importing it.
    spec = importlib.util.find_spec("face_recognition_models")
    try:
        import dlib  # noqa: F401
    except ImportError:
        spec = None
    if spec is None or not spec.submodule_search_locations:
        sys.exit("needs the bench extra: .venv/bin/pip install -e '.[bench]' (dlib-bin)")
    return Path(spec.submodule_search_locations[0]) / "models"


class Detector:
    """dlib's HOG face detector and 68-point shape predictor."""

    def __init__(self):
        import dlib

        model = face_models() / PREDICTOR
        self._dlib = dlib
        self.detect = dlib.get_frontal_face_detector()
        self.predict = dlib.shape_predictor(str(model))

    def box(self, image: np.ndarray, upsamples=(0, 1, 2)):
        """The largest face HOG finds (at the image's size, then upsampled), or None."""
        for upsample in upsamples:
            found = list(self.detect(image, upsample))
            if found:
                return max(found, key=lambda r: r.area())
        return None

    def landmarks(self, image: np.ndarray, box) -> np.ndarray:
        """``(68, 2)`` pixel positions: the mean of the predictions from ``box`` shifted
        and scaled by ``BOX_JITTER`` (a single prediction jumps by pixels between two
        renders that differ only in sampler noise; the mean of 27 settles)."""
        cx, cy = box.center().x, box.center().y
        half_w, half_h = 0.5 * box.width(), 0.5 * box.height()
        image = np.ascontiguousarray(image)
        points = []
        for scale in BOX_JITTER["scale"]:
            for dx in BOX_JITTER["shift"]:
                for dy in BOX_JITTER["shift"]:
                    x, y = cx + dx * half_w, cy + dy * half_h
                    jittered = self._dlib.rectangle(
                        round(x - scale * half_w),
                        round(y - scale * half_h),
                        round(x + scale * half_w),
                        round(y + scale * half_h),
                    )
                    shape = self.predict(image, jittered)
                    points.append([[shape.part(i).x, shape.part(i).y] for i in range(68)])
        return np.mean(np.array(points, np.float64), axis=0)


MP_IBUG68 = (
    (127,),
    (234,),
    (93,),
    (132, 58),
    (58, 172),
    (136,),
    (150,),
    (176,),
    (152,),
    (400,),
    (379,),
    (365,),
    (397, 288),
    (361,),
    (323,),
    (454,),
    (356,),  # 0-16 jaw line
    (70,),
    (63,),
    (105,),
    (66,),
    (107,),
    (336,),
    (296,),
    (334,),
    (293,),
    (300,),  # brows
    (168, 6),
    (197, 195),
    (5,),
    (4,),
    (75,),
    (97,),
    (2,),
    (326,),
    (305,),  # 27-35 nose
    (33,),
    (160,),
    (158,),
    (133,),
    (153,),
    (144,),  # 36-41 the subject's right eye
    (362,),
    (385,),
    (387,),
    (263,),
    (373,),
    (380,),  # 42-47 left eye
    (61,),
    (39,),
    (37,),
    (0,),
    (267,),
    (269,),
    (291,),
    (321,),
    (314,),
    (17,),
    (84,),
    (91,),  # 48-59 outer lips
    (78,),
    (82,),
    (13,),
    (312,),
    (308,),
    (317,),
    (14,),
    (87,),  # 60-67 inner lips
)
"""For each iBUG 68 point, the MediaPipe Face Mesh points whose mean stands for it (the
correspondence in common use, e.g. github.com/PeizhiYan/Mediapipe_2_Dlib_Landmarks);
lid pairs (37, 41), (38, 40), (43, 47), (44, 46) are Face Mesh's 160/144, 158/153,
385/380 and 387/373."""


class MediaPipeDetector:
    """MediaPipe Face Mesh in ``.venv-mediapipe``, run once over a batch of images."""

    def __init__(self, python: Path = MEDIAPIPE_PYTHON):
        self.python = python

    @property
    def available(self) -> bool:
        return self.python.exists()

    def landmarks(self, images: list[np.ndarray]) -> list[np.ndarray | None]:
        """``(68, 2)`` pixel positions (``MP_IBUG68``) of each sRGB image, or None where
        Face Mesh finds no face."""
        import json
        import subprocess

        from PIL import Image

        with tempfile.TemporaryDirectory() as tmp:
            paths = []
            for i, image in enumerate(images):
                paths.append(str(Path(tmp) / f"{i:05d}.png"))
                Image.fromarray(image).save(paths[-1])
            run = subprocess.run(
                [str(self.python), str(MEDIAPIPE_SCRIPT), *paths],
                capture_output=True,
                text=True,
                check=False,
            )
            if run.returncode != 0:
                raise RuntimeError(f"{MEDIAPIPE_SCRIPT.name}: {run.stderr.strip()[-500:]}")
            found = json.loads(run.stdout)
        out = []
        for path in paths:
            mesh = found[path]
            if mesh is None:
                out.append(None)
                continue
            mesh = np.asarray(mesh, np.float64)
            out.append(np.array([mesh[list(ix)].mean(axis=0) for ix in MP_IBUG68]))
        return out


def measure_pose(au: int, p0: np.ndarray, p: np.ndarray) -> tuple[float, dict]:
    """``MEASURES[au]`` of landmarks ``p`` against neutral ``p0`` (same yaw)."""
    iod = float(np.linalg.norm(p0[36] - p0[45]))
    return MEASURES[au].fn(p0, p, p - p0, iod)


def describe(p0: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """``EMOTION_MEASURES`` of an apex against neutral."""
    out = {}
    for name, (au, part) in EMOTION_MEASURES.items():
        value, parts = measure_pose(au, p0, p)
        if au == 5:
            value = parts["aperture_change"]
        out[name] = round(parts[part] if part else value, 2)
    return out


# --------------------------------------------------------------------------- outputs


def crop_png(
    path: Path,
    neutral: np.ndarray,
    posed: np.ndarray,
    p0: np.ndarray,
    region: str,
    label: str,
    scale: int = 3,
) -> np.ndarray:
    """Neutral, E and |E - neutral| x4 of a landmark region side by side, upscaled;
    written to ``path`` and returned ``(H, W, 3) uint8`` for the sheet of all crops."""
    from PIL import Image, ImageDraw

    pts = p0[list(REGIONS[region])]
    lo, hi = pts.min(0), pts.max(0)
    margin = 0.15 * (hi - lo).max()
    h, w = neutral.shape[:2]
    x0, y0 = (max(0, int(v - margin)) for v in lo)
    x1, y1 = int(min(w, hi[0] + margin)), int(min(h, hi[1] + margin))
    a, b = neutral[y0:y1, x0:x1], posed[y0:y1, x0:x1]
    diff = np.clip(4 * np.abs(a.astype(np.int16) - b.astype(np.int16)), 0, 255).astype(np.uint8)
    panels = [
        Image.fromarray(x).resize(((x1 - x0) * scale, (y1 - y0) * scale), Image.LANCZOS)
        for x in (a, b, diff)
    ]
    bar = 16
    sheet = Image.new("RGB", (sum(p.width for p in panels), panels[0].height + bar), "white")
    draw = ImageDraw.Draw(sheet)
    x = 0
    for panel, caption in zip(panels, ("neutral", label, "|diff| x4"), strict=True):
        sheet.paste(panel, (x, bar))
        draw.text((x + 3, 2), caption, fill="black")
        x += panel.width
    import io

    buffer = io.BytesIO()
    sheet.save(buffer, format="PNG")
    files.write_bytes(path, buffer.getvalue())
    return np.asarray(sheet)


def overlay_png(path: Path, image: np.ndarray, points: np.ndarray, scale: int = 3) -> None:
    """The render upscaled with dlib's 68 points drawn and numbered (to check a fit)."""
    import io

    from PIL import Image, ImageDraw

    h, w = image.shape[:2]
    big = Image.fromarray(image).resize((w * scale, h * scale), Image.LANCZOS)
    draw = ImageDraw.Draw(big)
    for i, (x, y) in enumerate(points * scale):
        draw.ellipse([x - 2, y - 2, x + 2, y + 2], outline=(255, 0, 0))
        draw.text((x + 3, y - 4), str(i), fill=(0, 0, 255))
    buffer = io.BytesIO()
    big.save(buffer, format="PNG")
    files.write_bytes(path, buffer.getvalue())


def write_jpg(path: Path, image: np.ndarray) -> None:
    """An sRGB uint8 image as a JPG, atomically."""
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=95)
    files.write_bytes(path, buffer.getvalue())


# --------------------------------------------------------------------------- main


def _median(values):
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aus", default=None, help="comma-separated AU keys (default: all facial)")
    ap.add_argument(
        "--yaws",
        default=",".join(f"{y:g}" for y in YAWS),
        help="comma-separated degrees; write --yaws=-15,15 when the first is negative",
    )
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument(
        "--denoise",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="denoise the renders (OIDN, as render.denoise); the default, since "
        "sampler noise moves dlib's points by several %% IOD at 16 spp",
    )
    ap.add_argument("--seed", type=int, default=None, help="sampler seed (default: the config's)")
    ap.add_argument("--mapping", choices=("thesis", "emfacs", "both"), default="both")
    ap.add_argument(
        "--lighting",
        choices=config.LIGHTING,
        default=None,
        help="lighting preset of every render (default: the configs')",
    )
    ap.add_argument(
        "--emotions",
        action="store_true",
        help="only render the emotion apexes and save them as JPGs in --out",
    )
    ap.add_argument("--no-emotions", action="store_true", help="AUs only")
    ap.add_argument(
        "--out",
        type=Path,
        default=ROOT / "benchmarks" / "results" / "expressions",
        help="folder for crops (and the --emotions JPGs)",
    )
    ap.add_argument("--json", type=Path, default=RESULTS)
    ap.add_argument(
        "--mediapipe",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also measure with MediaPipe Face Mesh (needs .venv-mediapipe: "
        "bash benchmarks/setup_mediapipe.sh); it gives the lid AUs' verdict",
    )
    ap.add_argument(
        "--overlays",
        action="store_true",
        help="also write <out>/landmarks/<pose>_yaw<+yy>.png with dlib's points",
    )
    args = ap.parse_args(argv)

    yaws = [float(y) for y in args.yaws.split(",")]
    overrides = {"resolution": (args.resolution, args.resolution), "spp": args.spp}
    if args.lighting:
        overrides["lighting"] = args.lighting
    mappings = ("thesis", "emfacs") if args.mapping == "both" else (args.mapping,)
    if args.emotions:
        keys = []
    elif args.aus:
        keys = [facs.parse_au(k.strip()) for k in args.aus.split(",") if k.strip()]
    else:
        keys = face_aus()
    keys = [k for k in keys if k.number in MEASURES]
    t_start = time.perf_counter()
    base_cfg = with_render(config.load(RIG_CONFIG, overrides), args.denoise, args.seed)
    stages = [Stage(base_cfg)]
    stage = stages[0]
    names = stage.rig.channel_names
    t_rig = time.perf_counter() - t_start

    emotion_rows = []  # (mapping, emotion, stage, factors, AU intensities)
    if not args.no_emotions:
        for mapping in mappings:
            for emotion in facs.EMOTIONS:
                cfg = with_render(
                    load_config(ROOT / "configs" / f"{emotion}.yaml", overrides, mapping),
                    args.denoise,
                    args.seed,
                )
                if cfg.mapping != mapping:
                    raise SystemExit(
                        f"configs/{emotion}.yaml: mapping {cfg.mapping}, not {mapping}"
                    )
                owner = next((s for s in stages if same_rig(s.cfg, cfg)), None)
                if owner is None:  # an emotion config with its own zones or muscles
                    owner = Stage(cfg)
                    stages.append(owner)
                emotion_rows.append((mapping, emotion, owner, *apex_pose(cfg, owner.rig)))

    factors = np.zeros((1 + len(keys), len(names)), np.float32)
    for i, key in enumerate(keys):
        factors[1 + i] = facs.channel_factors({key: 1.0}, names)
    t0 = time.perf_counter()
    au_images = stage.images(factors, [{}] + [{str(k): 1.0} for k in keys], yaws)  # [0]: neutral
    emo_images = [owner.images(f[None], [aus], yaws)[0] for _, _, owner, f, aus in emotion_rows]
    for owner in stages[1:]:  # its own neutral, for its own emotions
        owner.neutral = owner.images(
            np.zeros((1, len(owner.rig.channel_names)), np.float32), [{}], yaws
        )[0]
    reseeded = None
    if not args.emotions:  # the instrument's noise: neutral with another sampler seed
        stage.renderer.seed += 1
        reseeded = stage.images(factors[:1], [{}], yaws)[0]
        stage.renderer.seed -= 1
    t_render = time.perf_counter() - t0
    n_renders = (len(factors) + len(emotion_rows) + len(stages) - args.emotions) * len(yaws)

    if args.emotions:
        args.out.mkdir(parents=True, exist_ok=True)
        for (mapping, emotion, *_), row in zip(emotion_rows, emo_images, strict=True):
            for yaw, shot in zip(yaws, row, strict=True):
                write_jpg(args.out / f"{mapping}_{emotion}_yaw{int(yaw):+03d}.jpg", shot.rgb)
        for yaw, shot in zip(yaws, au_images[0], strict=True):
            write_jpg(args.out / f"neutral_yaw{int(yaw):+03d}.jpg", shot.rgb)
        print(
            f"wrote {len(emotion_rows) * len(yaws) + len(yaws)} JPGs to {args.out} "
            f"({n_renders} renders in {t_render:.1f} s, {stage.variant})"
        )
        return 0

    t0 = time.perf_counter()
    det = Detector()
    mp_det = MediaPipeDetector()
    use_mp = args.mediapipe and mp_det.available
    if args.mediapipe and not use_mp:
        print(
            f"MediaPipe: no {mp_det.python} (bash benchmarks/setup_mediapipe.sh); "
            "the lid AUs are judged by dlib"
        )
    mp_points = {}  # id(Shot) -> (68, 2) or None
    if use_mp:
        shots = [shot for row in au_images for shot in row] + list(reseeded)
        for shot, points in zip(shots, mp_det.landmarks([shot.rgb for shot in shots]), strict=True):
            mp_points[id(shot)] = points

    def mp_measure(number, neutral, posed):
        q0, q = mp_points.get(id(neutral)), mp_points.get(id(posed))
        if q0 is None or q is None:
            return None
        return round(measure_pose(number, q0, q)[0], 2)

    boxes, neutral_pts, found_neutral, eye_boxes = {}, {}, {}, {}
    for j, yaw in enumerate(yaws):
        box = det.box(au_images[0][j].rgb)
        found_neutral[yaw] = box is not None
        if box is not None:
            boxes[yaw] = box
            neutral_pts[yaw] = det.landmarks(au_images[0][j].rgb, box)
            eye_boxes[yaw] = {side: eye_box(neutral_pts[yaw], side) for side in LID_PAIRS}
            if args.overlays:
                overlay_png(
                    args.out / "landmarks" / f"neutral_yaw{int(yaw):+03d}.png",
                    au_images[0][j].rgb,
                    neutral_pts[yaw],
                )

    def fit(image, yaw):
        if yaw not in boxes:
            return None, False
        return det.landmarks(image, boxes[yaw]), det.box(image, (0, 1)) is not None

    def sclera_change(shot, neutral, yaw, sides="RL"):
        """% change of the sclera pixels inside the neutral eye boxes."""

        def count(s):
            return sum(int(s.sclera[eye_boxes[yaw][side]].sum()) for side in sides)

        return 100.0 * (count(shot) - count(neutral)) / max(count(neutral), 1)

    au_results = []
    crops: list[np.ndarray] = []  # the surface AUs' crop strips, for surface_crops.jpg
    crop_names: list[str] = []
    for i, key in enumerate(keys):
        measure = MEASURES[key.number]
        per_yaw = {}
        for j, yaw in enumerate(yaws):
            p, found = fit(au_images[1 + i][j].rgb, yaw)
            mp_value = mp_measure(key.number, au_images[0][j], au_images[1 + i][j])
            if p is None:
                per_yaw[f"{yaw:+g}"] = {"value": None, "face_found": False, "mediapipe": mp_value}
                continue
            if args.overlays:
                overlay_png(
                    args.out / "landmarks" / f"{key}_yaw{int(yaw):+03d}.png",
                    au_images[1 + i][j].rgb,
                    p,
                )
            value, parts = measure_pose(key.number, neutral_pts[yaw], p)
            per_yaw[f"{yaw:+g}"] = {
                "value": round(value, 2),
                "face_found": found,
                "mediapipe": mp_value,
                **{k: round(v, 2) for k, v in parts.items()},
            }
            if measure.unit == "aperture":
                change = sclera_change(au_images[1 + i][j], au_images[0][j], yaw, measure.sides)
                per_yaw[f"{yaw:+g}"]["sclera"] = round(measure.sign * change, 2)
        values = [r["value"] for r in per_yaw.values()]
        med = _median(values)
        mp_med = _median([r["mediapipe"] for r in per_yaw.values()])
        dlib_verdict = mp_verdict = sclera_med = sclera_verdict = None
        if measure.target is not None:
            dlib_verdict = "PASS" if med is not None and med >= measure.target else "FAIL"
            if use_mp:
                mp_verdict = "PASS" if mp_med is not None and mp_med >= measure.target else "FAIL"
        verdict_by = "mediapipe" if measure.unit == "aperture" and use_mp else "dlib"
        verdict = mp_verdict if verdict_by == "mediapipe" else dlib_verdict
        if measure.unit == "aperture":
            sclera_med = _median([r.get("sclera") for r in per_yaw.values()])
            if measure.target is not None and sclera_med is not None:
                sclera_verdict = "PASS" if sclera_med >= measure.target else "FAIL"
        au_results.append(
            {
                "au": str(key),
                "name": key.unit.name,
                "measure": measure.what,
                "unit": measure.unit,
                "target": measure.target,
                "median": None if med is None else round(med, 2),
                "min": None if med is None else round(min(v for v in values if v is not None), 2),
                "verdict": verdict,
                "verdict_by": verdict_by,
                "dlib_verdict": dlib_verdict,
                "mediapipe_median": None if mp_med is None else round(mp_med, 2),
                "mediapipe_verdict": mp_verdict,
                "yaws": per_yaw,
                "sclera_median": None if sclera_med is None else round(sclera_med, 2),
                "sclera_verdict": sclera_verdict,
            }
        )
        if key.number in SURFACE_AUS and 0.0 in neutral_pts:
            j = yaws.index(0.0)
            crops.append(
                crop_png(
                    args.out / f"crop_AU{key.number}.png",
                    au_images[0][j].rgb,
                    au_images[1 + i][j].rgb,
                    neutral_pts[0.0],
                    CROP_REGION[key.number],
                    f"{key} at E",
                )
            )
            crop_names.append(f"{key} {key.unit.name}")
    if crops:
        media.write_contact_sheet(
            args.out / "surface_crops.jpg",
            crops,
            crop_names,
            columns=1,
            max_width=1200,
            title=f"surface AUs at yaw 0: neutral, at E, |diff| x4 "
            f"({args.resolution}^2, {args.spp} spp)",
        )

    noise = {}  # the largest |value| any measure gives the reseeded neutral, per yaw
    for j, yaw in enumerate(yaws):
        p, _ = fit(reseeded[j].rgb, yaw)
        if p is None:
            continue
        values = {"iod": [], "aperture": []}
        for number, m in MEASURES.items():
            values[m.unit].append(abs(measure_pose(number, neutral_pts[yaw], p)[0]))
        noise[f"{yaw:+g}"] = {
            "iod_percent": round(max(values["iod"]), 2),
            "aperture_percent": round(max(values["aperture"]), 2),
            "sclera_percent": round(abs(sclera_change(reseeded[j], au_images[0][j], yaw)), 2),
        }
        mp_values = {"iod": [], "aperture": []}
        for number, m in MEASURES.items():
            value = mp_measure(number, au_images[0][j], reseeded[j])
            if value is not None:
                mp_values[m.unit].append(abs(value))
        if mp_values["iod"]:
            noise[f"{yaw:+g}"]["mediapipe_iod_percent"] = max(mp_values["iod"])
            noise[f"{yaw:+g}"]["mediapipe_aperture_percent"] = max(mp_values["aperture"])

    emotion_results = []
    for (mapping, emotion, owner, *_), row in zip(emotion_rows, emo_images, strict=True):
        own_neutral = getattr(owner, "neutral", None)
        per_yaw = {}
        for j, yaw in enumerate(yaws):
            p, found = fit(row[j].rgb, yaw)
            ref, ref_shot = neutral_pts.get(yaw), au_images[0][j]
            if own_neutral is not None and yaw in boxes:
                ref, ref_shot = det.landmarks(own_neutral[j].rgb, boxes[yaw]), own_neutral[j]
            if args.overlays and p is not None:
                overlay_png(
                    args.out / "landmarks" / f"{mapping}_{emotion}_yaw{int(yaw):+03d}.png",
                    row[j].rgb,
                    p,
                )
            per_yaw[f"{yaw:+g}"] = (
                {
                    "face_found": found,
                    **describe(ref, p),
                    "sclera_%": round(sclera_change(row[j], ref_shot, yaw), 2),
                }
                if p is not None
                else {"face_found": False}
            )
        emotion_results.append({"mapping": mapping, "emotion": emotion, "yaws": per_yaw})
    t_detect = time.perf_counter() - t0

    print_tables(au_results, emotion_results, yaws)
    print(
        "\nnoise floor (neutral with another sampler seed, largest |measure|): "
        + "; ".join(
            f"{y}: {v['iod_percent']:.1f} %IOD, {v['aperture_percent']:.1f} %ap, "
            f"{v['sclera_percent']:.1f} %sclera"
            + (
                f"; MediaPipe {v['mediapipe_iod_percent']:.1f} %IOD, "
                f"{v['mediapipe_aperture_percent']:.1f} %ap"
                if "mediapipe_iod_percent" in v
                else ""
            )
            for y, v in noise.items()
        )
    )
    failed = [r["au"] for r in au_results if r["verdict"] == "FAIL"]
    summary = {
        "resolution": args.resolution,
        "spp": args.spp,
        "variant": stage.variant,
        "lighting": base_cfg.render.lighting,
        "yaws": yaws,
        "asset_hash": stage.rig.asset_hash,
        "neutral_face_found": {f"{y:+g}": v for y, v in found_neutral.items()},
        "neutral_iod_px": {
            f"{y:+g}": round(float(np.linalg.norm(p[36] - p[45])), 2)
            for y, p in neutral_pts.items()
        },
        "neutral_aperture_px": {f"{y:+g}": round(aperture(p), 2) for y, p in neutral_pts.items()},
        "seconds": {
            "rig_and_scene": round(t_rig, 2),
            "render": round(t_render, 2),
            "renders": n_renders,
            "detect_and_measure": round(t_detect, 2),
        },
        "targets": {"iod_percent": IOD_TARGET, "aperture_percent": APERTURE_TARGET},
        "mediapipe": use_mp,
        "noise_floor": noise,
        "aus": au_results,
        "emotions": emotion_results,
        "failed": failed,
    }
    files.write_json(args.json, summary)
    print(
        f"\n{n_renders} renders in {t_render:.1f} s ({stage.variant}, {args.resolution}^2, "
        f"{args.spp} spp), detection {t_detect:.1f} s; neutral face found: "
        + ", ".join(f"{y:+g}:{'y' if v else 'n'}" for y, v in found_neutral.items())
    )
    print(
        f"wrote {args.json}"
        + (f" and crops in {args.out}" if any(k.number in SURFACE_AUS for k in keys) else "")
    )
    if keys:
        n_targeted = sum(r["verdict"] is not None for r in au_results)
        print(
            f"{n_targeted - len(failed)} of {n_targeted} targeted AUs pass"
            + (f"; failing: {', '.join(failed)}" if failed else "")
        )
    return 1 if failed else 0


def print_tables(au_results: list[dict], emotion_results: list[dict], yaws) -> None:
    """The per-AU table (value per yaw, median, min, verdict; for the lids also the sclera
    measure's median and verdict) and the apex table at yaw 0."""

    def cell(v):
        return f"{v:7.1f}" if v is not None else "      -"

    if au_results:
        head = "".join(f"{f'{y:+g}':>7}" for y in yaws)
        print(
            f"{'AU':<5} {'name':<20} {'unit':<4}{head} {'median':>7} {'min':>7} "
            f"{'target':>6}  dlib     {'MP':>7} MP       {'sclera':>7} sclera   measure"
        )
        print(f"{'':<30}(dlib per yaw; MP: MediaPipe's median; the lids' verdict is MP's)")
        for r in au_results:
            unit = "%IOD" if r["unit"] == "iod" else "%ap"
            vals = "".join(cell(v["value"]) for v in r["yaws"].values())
            target = f"{r['target']:6.0f}" if r["target"] is not None else "     -"
            sclera = cell(r.get("sclera_median"))
            print(
                f"{r['au']:<5} {r['name'][:20]:<20} {unit:<4}{vals} {cell(r['median'])} "
                f"{cell(r['min'])} {target}  {r['dlib_verdict'] or '  -  ':<7}  "
                f"{cell(r['mediapipe_median'])} {r['mediapipe_verdict'] or '  -  ':<7}  "
                f"{sclera} {r.get('sclera_verdict') or '  -  ':<7}  {r['measure']}"
            )
    if emotion_results:
        y0 = "+0" if 0.0 in yaws else f"{yaws[0]:+g}"
        cols = [*EMOTION_MEASURES, "sclera_%"]
        print(f"\napexes at yaw {y0} (% IOD; aperture_% and sclera_% of neutral):")
        print(f"{'mapping':<7} {'emotion':<10}" + "".join(f"{c[:12]:>13}" for c in cols))
        for r in emotion_results:
            v = r["yaws"][y0]
            vals = "".join(f"{v[c]:13.1f}" if c in v else f"{'-':>13}" for c in cols)
            print(f"{r['mapping']:<7} {r['emotion']:<10}{vals}")


if __name__ == "__main__":
    sys.exit(main())
