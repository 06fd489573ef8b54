"""MediaPipe Face Mesh landmarks of rendered images: a second external detector.

Runs in its own virtualenv (``bash benchmarks/setup_mediapipe.sh`` makes
``.venv-mediapipe``), because MediaPipe's wheel pins packages the project's
environment does not want (numpy < 2, protobuf < 5, jax, a GUI OpenCV). Its face
landmark model ships inside the wheel (``mediapipe/modules/face_landmark``), so
nothing is downloaded. ``bench_expressions.py`` calls it as a subprocess::

    .venv-mediapipe/bin/python benchmarks/landmarks_mediapipe.py IMG.png ... > points.json

Prints one JSON object: image path -> ``(478, 2)`` pixel positions (x right, y down;
468 mesh points and 10 iris points, ``refine_landmarks``), or null where no face is
found. Static-image mode: every image is fitted on its own, with no tracking between
images.
"""

from __future__ import annotations

import json
import sys


def main(paths: list[str]) -> int:
    import mediapipe as mp
    import numpy as np
    from PIL import Image

    mesh = mp.solutions.face_mesh.FaceMesh(
        static_image_mode=True,
        refine_landmarks=True,
        max_num_faces=1,
        min_detection_confidence=0.3,
    )
    found = {}
    for path in paths:
        image = np.asarray(Image.open(path).convert("RGB"))
        result = mesh.process(image)
        if not result.multi_face_landmarks:
            found[path] = None
            continue
        h, w = image.shape[:2]
        found[path] = [[p.x * w, p.y * h] for p in result.multi_face_landmarks[0].landmark]
    json.dump(found, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
