"""Face-detector check of the head asset (a plain script, not part of the test run).

Renders the neutral head at 256 x 256 from yaw -30, -15, 0, 15, 30 degrees with the
asset preview's three-point light and runs

* OpenCV's Haar frontal-face cascade: exactly one face is required at 0 and +-15 deg;
* if ``dlib`` and ``face_recognition_models`` are installed, dlib's HOG detector and its
  68-point predictor: pixel error of the predicted mouth corners (iBUG 48, 54) and of
  all 68 points against the projected 3D landmark vertices of ``landmarks.json``.

Usage::

    python benchmarks/bench_face_detect.py [--asset assets/head] [--spp 64] [--save DIR]

Exit status 1 if the Haar requirement fails.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.assets import preview  # noqa: E402


def _dlib():
    try:
        import dlib
        import face_recognition_models as frm
    except ImportError:
        return None
    return dlib.get_frontal_face_detector(), dlib.shape_predictor(
        frm.pose_predictor_model_location()
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--asset", type=Path, default=ROOT / "assets" / "head")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--save", type=Path, default=None, help="write the renders here")
    args = ap.parse_args(argv)

    import cv2

    cascade = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")
    dl = _dlib()
    meta, meshes = preview.load_asset_meshes(args.asset)
    skin_v = meshes["skin.obj"][0].astype(np.float64)
    lms = json.loads((args.asset / "landmarks.json").read_text())
    ibug = np.array(lms["ibug68"])

    t0 = time.perf_counter()
    imgs = preview.render_views(args.asset, preview.YAWS, args.size, args.spp)
    t_render = time.perf_counter() - t0
    ok = True
    rows = []
    for yaw, img in zip(preview.YAWS, imgs, strict=True):
        im8 = preview.to_srgb8(img)
        gray = cv2.cvtColor(im8, cv2.COLOR_RGB2GRAY)
        faces = cascade.detectMultiScale(gray, scaleFactor=1.1, minNeighbors=5, minSize=(40, 40))
        n_haar = len(faces)
        if abs(yaw) <= 15 and n_haar != 1:
            ok = False
        row = {"yaw": yaw, "haar_faces": n_haar}
        if dl is not None:
            det, pred = dl
            dets = det(im8, 1)
            row["dlib_faces"] = len(dets)
            if len(dets):
                shape = pred(im8, dets[0])
                got = np.array([[shape.part(i).x, shape.part(i).y] for i in range(68)], float)
                # dlib reports integer pixel indices; projected points are continuous
                # coordinates with pixel centres at +0.5.
                ref = preview.project(skin_v[ibug], yaw, args.size) - 0.5
                err = np.linalg.norm(got - ref, axis=1)
                row["mouth_corner_err_px"] = [round(float(err[48]), 2), round(float(err[54]), 2)]
                row["mean_68_err_px"] = round(float(err.mean()), 2)
                # Inter-ocular distance normalises errors across image sizes.
                iod = np.linalg.norm(ref[36] - ref[45])
                row["mean_68_err_iod"] = round(float(err.mean() / iod), 3)
        if args.save:
            from PIL import Image

            args.save.mkdir(parents=True, exist_ok=True)
            out = im8.copy()
            for x, y, w, h in faces:
                out[y, x : x + w] = out[y + h - 1, x : x + w] = (0, 255, 0)
                out[y : y + h, x] = out[y : y + h, x + w - 1] = (0, 255, 0)
            Image.fromarray(out).save(args.save / f"detect_yaw{int(yaw):+03d}.png")
        rows.append(row)
        print(json.dumps(row))
    print(f"render time for {len(imgs)} views: {t_render:.1f} s; dlib: {dl is not None}")
    print("haar requirement (exactly one face at 0 and +-15 deg):", "PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
