"""Find the iBUG-68 points on MakeHuman's hm08 head (``pipeline.assets.people.HM08_IBUG68``).

    .venv/bin/python scripts/find_hm08_landmarks.py ANNY_WHEEL [--image hm08.png]

Renders hm08's head from the front with Mitsuba (grey, a sun and sky), runs dlib's HOG
detector and 68-point predictor (``face_recognition_models``, the ``bench`` extra) on
the image, casts a ray through each point and prints the hm08 vertex nearest to where
it hits, -1 where it misses the head (below the chin). Run once; the tuple is pasted
into ``pipeline/assets/people.py``.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline import jit  # noqa: E402
from pipeline.assets.people import BODY_VERTICES, EYE_JOINTS, read_anny  # noqa: E402

SIDE = 768
FOV = 16.0
DISTANCE = 0.7
"""Metres from the eyes' midpoint to the camera (a 16-degree lens frames the head)."""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("anny", type=Path, help="the anny wheel (.whl) or its package folder")
    p.add_argument("--image", type=Path, help="also write the render with the points")
    args = p.parse_args()
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("needs the bench extra: .venv/bin/pip install -e '.[bench]'")
    import dlib

    jit.prepare_llvm()
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    anny = read_anny(args.anny)
    p_all = anny.positions
    faces = anny.faces[(p_all[anny.faces][:, :, 1] > 0.62).all(axis=1)]
    mesh = mi.Mesh("hm08", len(p_all), len(faces))
    params = mi.traverse(mesh)
    params["vertex_positions"] = p_all.astype(np.float32).ravel().tolist()
    params["faces"] = faces.astype(np.uint32).ravel().tolist()
    params.update()
    centre = np.mean([p_all[a:b].mean(0) for a, b in EYE_JOINTS], axis=0) - [0.0, 0.025, 0.0]
    sensor = {
        "type": "perspective",
        "fov": FOV,
        "to_world": mi.ScalarTransform4f().look_at(
            origin=(centre + [0.0, 0.0, DISTANCE]).tolist(), target=centre.tolist(), up=[0, 1, 0]
        ),
        "film": {"type": "hdrfilm", "width": SIDE, "height": SIDE, "rfilter": {"type": "box"}},
        "sampler": {"type": "independent", "sample_count": 64},
    }
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 3},
        "sensor": sensor,
        "head": mesh,
        "sky": {"type": "constant", "radiance": 0.35},
        "sun": {"type": "directional", "direction": [-0.2, -0.3, -1.0], "irradiance": 2.0},
    })  # fmt: skip
    linear = np.array(mi.render(scene))
    srgb = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
    image = (np.clip(srgb, 0.0, 1.0) * 255.0).astype(np.uint8)
    models = Path(spec.submodule_search_locations[0]) / "models"
    predict = dlib.shape_predictor(str(models / "shape_predictor_68_face_landmarks.dat"))
    boxes = dlib.get_frontal_face_detector()(image, 1)
    if not boxes:
        sys.exit("dlib found no face on the hm08 render")
    shape = predict(image, max(boxes, key=lambda r: r.area()))
    points = np.array([[shape.part(i).x, shape.part(i).y] for i in range(68)], np.float64)
    camera = scene.sensors()[0]
    found = []
    head = np.unique(faces)
    head = head[head < BODY_VERTICES]
    for x, y in points:
        ray, _ = camera.sample_ray(0.0, 0.5, mi.ScalarPoint2f((x + 0.5) / SIDE, (y + 0.5) / SIDE),
                                   mi.ScalarPoint2f(0.5, 0.5))  # fmt: skip
        hit = scene.ray_intersect(ray)
        if not hit.is_valid():
            found.append(-1)
            continue
        at = np.array([hit.p[0], hit.p[1], hit.p[2]])
        found.append(int(head[np.argmin(np.linalg.norm(p_all[head] - at, axis=1))]))
    print("HM08_IBUG68 = (" + ", ".join(map(str, found)) + ")")
    if args.image:
        from PIL import Image, ImageDraw

        marked = Image.fromarray(image)
        draw = ImageDraw.Draw(marked)
        for x, y in points:
            draw.ellipse([x - 2, y - 2, x + 2, y + 2], fill=(255, 0, 0))
        marked.save(args.image)


if __name__ == "__main__":
    main()
