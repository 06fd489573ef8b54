"""The people bake: its registration maths, and the committed people.npz against its
sources (the anny wheel itself is not needed: the bake runs once, by hand)."""

from __future__ import annotations

import numpy as np
from helpers import REPO

from pipeline.assets import mesh, people

HEAD = REPO / "assets" / "head"


def test_similarity_recovers_a_known_transform():
    rng = np.random.default_rng(3)
    src = rng.normal(size=(40, 3))
    angle = 0.4
    rotation = np.array(
        [[np.cos(angle), 0.0, np.sin(angle)], [0.0, 1.0, 0.0], [-np.sin(angle), 0.0, np.cos(angle)]]
    )
    dst = 0.93 * src @ rotation.T + np.array([0.1, -0.2, 0.05])
    scale, found, shift = people.similarity(src, dst)
    assert abs(scale - 0.93) < 1e-9
    np.testing.assert_allclose(found, rotation, atol=1e-9)
    np.testing.assert_allclose(shift, [0.1, -0.2, 0.05], atol=1e-9)


def test_closest_points_match_brute_force():
    rng = np.random.default_rng(5)
    positions = rng.normal(size=(300, 3))
    faces = rng.integers(0, 300, size=(400, 3))
    faces = faces[
        (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    ]
    queries = rng.normal(size=(50, 3))
    point, distance, face, bary = mesh.closest_points(
        positions, faces, queries, candidates=len(faces)
    )
    for q, d in zip(queries, distance, strict=True):
        a, b, c = (positions[faces[:, k]] for k in range(3))
        brute, _ = mesh.closest_on_triangles(np.repeat(q[None], len(faces), 0), a, b, c)
        assert d <= np.linalg.norm(brute - q, axis=1).min() + 1e-12
    corners = positions[faces[face]]
    np.testing.assert_allclose(np.einsum("nk,nkj->nj", bary, corners), point, atol=1e-12)


def test_extremes_lie_on_their_rings():
    import trimesh

    skin = trimesh.load(HEAD / "skin.obj", process=False, maintain_order=True)
    p = np.asarray(skin.vertices, np.float64)
    found = people.extremes(p)
    assert len(found) == 3 + sum(len(a) for _, a in people.RINGS)
    assert p[found[0], 1] == p[np.abs(p[:, 0]) < 0.012, 1].max()  # the crown
    heights = [y for y, azimuths in people.RINGS for _ in azimuths]
    assert np.all(np.abs(p[found[3:], 1] - heights) < 0.008)


def test_committed_people_npz_belongs_to_the_committed_skin():
    with np.load(HEAD / people.FILE) as data:
        source = bytes(data["source"]).decode()
        corner, bary = data["corr.vertex"], data["corr.bary"]
        names = bytes(data["targets"]).decode().split("\n")
        head = int(data["head_vertices"][0])
        assert all(int(data[f"{n}.index"].max(initial=0)) < head for n in names)
    assert source == people.source_digest(HEAD), "skin.obj changed: re-run the people bake"
    assert corner.max() < head and np.allclose(bary.sum(axis=1), 1.0, atol=1e-5)
    assert len(names) == 362 and len(set(names)) == len(names)
