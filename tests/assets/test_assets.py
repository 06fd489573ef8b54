"""Checks of the committed head asset in ``assets/head`` (no rebuild; fast).

Run ``python -m pipeline.assets build`` to regenerate the asset after changing
``pipeline/assets``; these tests then check the new files.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from pipeline.assets import groups as groups_mod
from pipeline.assets import mesh, sculpt, textures, uv
from pipeline.assets.build import FILES
from pipeline.assets.noise import value_noise
from pipeline.assets.npz import save_npz
from pipeline.assets.params import HeadParams
from pipeline.assets.preview import read_obj

ASSET = Path(__file__).resolve().parents[2] / "assets" / "head"
PAIRS = ("brow", "mouth_corner", "upper_lid", "lower_lid", "cheek", "nasolabial")


@pytest.fixture(scope="module")
def meta() -> dict:
    return json.loads((ASSET / "asset.json").read_text())


@pytest.fixture(scope="module")
def skin():
    v, f, t = read_obj(ASSET / "skin.obj")
    return v.astype(np.float64), f.astype(np.int64), t


@pytest.fixture(scope="module")
def groups() -> dict:
    with np.load(ASSET / "groups.npz") as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def lms() -> dict:
    return json.loads((ASSET / "landmarks.json").read_text())


def test01_files_exist_and_fit_budget():
    sizes = {name: (ASSET / name).stat().st_size for name in FILES}
    assert all(s > 0 for s in sizes.values())
    assert sum(sizes.values()) < 20 * 2**20


def test02_trimesh_keeps_vertex_order(skin):
    v, f, t = skin
    m = trimesh.load(ASSET / "skin.obj", process=False, maintain_order=True)
    assert len(m.vertices) == len(v)
    np.testing.assert_allclose(m.vertices, v, atol=1e-9)
    np.testing.assert_array_equal(m.faces, f)
    np.testing.assert_allclose(m.visual.uv, t, atol=1e-9)


def test03_skin_vertex_count(skin, meta):
    v = skin[0]
    assert 20_000 <= len(v) <= 60_000
    assert meta["parts"][0]["vertices"] == len(v)


def test04_anatomy_orientation(skin, lms, meta):
    v = skin[0]
    named = lms["named"]
    brow_y = min(v[named["brow_mid_left"], 1], v[named["brow_mid_right"], 1])
    assert v[named["chin"], 1] < brow_y
    front = v[v[:, 2] > 0.0]
    assert v[named["nose_tip"], 2] == pytest.approx(front[:, 2].max(), abs=1e-9)
    assert v[named["mouth_corner_left"], 0] > 0.0 > v[named["mouth_corner_right"], 0]
    assert v[named["eye_outer_left"], 0] > v[named["eye_inner_left"], 0] > 0.0
    height = v[:, 1].max() - v[named["menton"], 1]
    assert 0.21 < height < 0.25
    assert meta["head_height"] == pytest.approx(height, abs=1e-5)


def test05_required_groups(skin, groups):
    n = len(skin[0])
    for name in groups_mod.REQUIRED:
        idx = groups[name]
        assert idx.dtype == np.uint32 and len(idx) > 20, name
        assert np.all(np.diff(idx.astype(np.int64)) > 0), name
        assert idx.max() < n
        w = groups.get(f"{name}.weights")
        if w is not None:
            assert w.dtype == np.float32 and len(w) == len(idx)
            assert w.min() >= 0.0 and w.max() <= 1.0
            assert w.max() > 0.95, name


@pytest.mark.parametrize("stem", PAIRS)
def test06_left_right_groups_mirror(skin, groups, stem):
    v = skin[0]
    left = v[groups[f"{stem}_left"]]
    right = v[groups[f"{stem}_right"]]
    assert np.all(left[:, 0] > -0.004) and np.all(right[:, 0] < 0.004)
    mirrored = left * np.array([-1.0, 1.0, 1.0])
    d, _ = cKDTree(right).query(mirrored)
    assert np.percentile(d, 98) < 0.003
    assert 0.85 < len(left) / len(right) < 1.15


def test07_jaw_and_lid_weights(skin, groups, lms):
    named = lms["named"]

    def weight(group, vid):
        idx = groups[group]
        k = np.searchsorted(idx, vid)
        if k < len(idx) and idx[k] == vid:
            return float(groups[f"{group}.weights"][k])
        return 0.0

    assert weight("jaw", named["chin"]) > 0.95
    assert weight("jaw", named["lip_lower_centre"]) > 0.95
    assert weight("jaw", named["lip_upper_centre"]) < 0.05
    assert weight("jaw", named["nose_tip"]) == 0.0
    for side in ("left", "right"):
        assert weight(f"upper_lid_{side}", named[f"upper_lid_{side}"]) > 0.9
        assert weight(f"lower_lid_{side}", named[f"lower_lid_{side}"]) > 0.9
        assert weight(f"upper_lid_{side}", named[f"brow_mid_{side}"]) < 0.05


def test08_eyes_sit_in_openings(skin, meta, lms):
    v = skin[0]
    named = lms["named"]
    for side in ("left", "right"):
        eye = meta["eyes"][side]
        c, r = np.array(eye["centre"]), eye["radius"]
        ev, _, euv = read_obj(ASSET / f"eye_{side}.obj")
        np.testing.assert_allclose(ev.mean(axis=0), c, atol=2e-4)
        assert np.linalg.norm(ev - c, axis=1) == pytest.approx(r, abs=2e-4)
        assert euv is not None and len(euv) == len(ev)
        assert np.linalg.norm(v - c, axis=1).min() > r
        xs = sorted(v[[named[f"eye_inner_{side}"], named[f"eye_outer_{side}"]], 0])
        assert xs[0] < c[0] < xs[1]
        assert v[named[f"lower_lid_{side}"], 1] < c[1] < v[named[f"upper_lid_{side}"], 1]
        # The pupil is visible: no skin in front of it within the pupil's radius.
        ahead = (v[:, 2] > c[2]) & (np.hypot(v[:, 0] - c[0], v[:, 1] - c[1]) < 0.002)
        assert not np.any(ahead)


def test09_landmarks(skin, lms):
    n = len(skin[0])
    v = skin[0]
    ib = np.array(lms["ibug68"])
    assert len(ib) == 68 and ib.min() >= 0 and ib.max() < n
    assert all(0 <= i < n for i in lms["named"].values())
    # iBUG "right" is the subject's right: x < 0 in head space.
    assert v[ib[0], 0] < 0 < v[ib[16], 0]
    assert v[ib[36], 0] < v[ib[39], 0] < 0 < v[ib[42], 0] < v[ib[45], 0]
    assert v[ib[48], 0] < 0 < v[ib[54], 0]
    assert v[ib[8], 1] < v[ib[:17], 1].min() + 0.002
    assert v[ib[30], 2] == pytest.approx(v[ib[27:36], 2].max())


@pytest.mark.parametrize(
    "name",
    [
        "skin",
        "eye_left",
        "eye_right",
        "cornea_left",
        "cornea_right",
        "teeth_upper",
        "teeth_lower",
        "mouth_cavity",
    ],
)
def test10_outward_winding(name):
    v, f, _ = read_obj(ASSET / f"{name}.obj")
    v = v.astype(np.float64)
    n = mesh.face_normals(v, f, normalize=False)  # length = 2 x area
    fc = v[f].mean(axis=1)
    out = np.einsum("ij,ij->i", n, fc - v.mean(axis=0))
    assert out.sum() > 0.0
    # Signed volume (divergence theorem) is positive only for outward winding.
    c = v.mean(axis=0)
    vol = np.einsum("ij,ij->i", v[f[:, 0]] - c, np.cross(v[f[:, 1]] - c, v[f[:, 2]] - c)).sum()
    assert vol > 0.0


def test11_skin_closed_except_mouth(skin):
    v, f, _ = skin
    # Weld the UV-seam copies (same position, other u) to see the surface's topology.
    uniq, inv = np.unique(v, axis=0, return_inverse=True)
    fw = inv.ravel()[f]
    assert len(mesh.nonmanifold_edges(fw)) == 0
    be = mesh.boundary_edges(fw.astype(np.uint32))
    bv = uniq[np.unique(be)]
    assert len(bv) > 10
    hp = HeadParams()
    # Every open edge belongs to the mouth opening, deep behind the lips.
    assert np.all(np.abs(bv[:, 0]) < 0.03)
    assert np.all(np.abs(bv[:, 1] - hp.mouth_y) < 0.015)
    assert np.all(bv[:, 2] < hp.mouth_z - 0.008)


def test12_textures(meta):
    from PIL import Image

    alb = Image.open(ASSET / meta["textures"]["skin_albedo"])
    nrm = Image.open(ASSET / meta["textures"]["skin_normal"])
    rough = Image.open(ASSET / meta["textures"]["skin_roughness"])
    assert alb.mode == "RGB" and nrm.mode == "RGB" and rough.mode == "L"
    assert alb.size[0] in (1024, 2048) and alb.size[0] == alb.size[1]
    n = np.asarray(nrm, np.float32) / 127.5 - 1.0
    assert np.all(n[..., 2] > 0.0)
    assert np.abs(np.linalg.norm(n, axis=2) - 1.0).max() < 0.03
    r = np.asarray(rough)
    assert 40 < r.mean() < 200


def test13_parts_metadata(meta):
    roles = {p["name"]: p["role"] for p in meta["parts"]}
    assert roles["skin"] == "skin" and roles["eye_left"] == "eye"
    assert roles["teeth_upper"] == "teeth" and roles["mouth_cavity"] == "mouth"
    assert meta["format_version"] >= 1
    assert np.linalg.norm(meta["jaw_hinge"]["axis"]) == pytest.approx(1.0)
    for p in meta["parts"]:
        assert (ASSET / p["file"]).exists()


def test14_determinism_small_pieces(tmp_path):
    hp = HeadParams()
    g = np.stack(np.meshgrid(*[np.linspace(-0.1, 0.12, 9)] * 3, indexing="ij"), -1)
    p = g.reshape(-1, 3).astype(np.float32)
    np.testing.assert_array_equal(sculpt.head_sdf(p, hp), sculpt.head_sdf(p.copy(), hp))
    np.testing.assert_array_equal(value_noise(p, 0.01, 3), value_noise(p, 0.01, 3))
    a = textures.eye_albedo(64, hp, 7)
    np.testing.assert_array_equal(a, textures.eye_albedo(64, hp, 7))
    np.testing.assert_array_equal(uv.skin_uv(p), uv.skin_uv(p))
    arrays = {"a": np.arange(5, dtype=np.uint32), "a.weights": np.ones(5, np.float32)}
    save_npz(tmp_path / "1.npz", arrays)
    save_npz(tmp_path / "2.npz", arrays)
    assert (tmp_path / "1.npz").read_bytes() == (tmp_path / "2.npz").read_bytes()
    with np.load(tmp_path / "1.npz") as z:
        np.testing.assert_array_equal(z["a"], arrays["a"])


def test15_relaxed_lids_cover_the_iris_top_and_meet_its_bottom(skin, meta):
    v = skin[0]
    for side in ("left", "right"):
        eye = meta["eyes"][side]
        c, iris = np.array(eye["centre"]), eye["iris_radius"]
        q = v - c
        # The skin nearest the pupil's vertical line, in front of the eye: the margins.
        line = (np.abs(q[:, 0]) < 0.0006) & (q[:, 2] > 0.006) & (np.linalg.norm(q, axis=1) < 0.02)
        up = q[line & (q[:, 1] > 0), 1].min()
        low = q[line & (q[:, 1] < 0), 1].max()
        # The upper lid hides 1-2 mm of the iris (a calm gaze, not a stare) ...
        assert iris - 0.0022 < up < iris - 0.0008, (side, up)
        # ... and the lower one sits at the iris' lower edge.
        assert -iris - 0.0008 < low < -iris + 0.0012, (side, low)


def test16_visible_skin_owns_its_texels(skin):
    """No front-facing skin shows texels painted for another surface (UV overlap)."""
    from pipeline.assets import bake

    v, f, t = skin
    size = 512
    prio = np.linalg.norm(v[f].mean(axis=1) - np.array(uv.PROJECTION_CENTRE), axis=1)
    ts = bake.rasterize(t.astype(np.float32), f.astype(np.uint32), size, prio)
    owned = np.bincount(ts.tri, minlength=len(f))
    px = np.stack([t[:, 0] * size, (1.0 - t[:, 1]) * size], axis=1)[f]
    e1, e2 = px[:, 1] - px[:, 0], px[:, 2] - px[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    n = mesh.face_normals(v, f)
    c = v[f].mean(axis=1)
    # The face's front, outside the eye sockets and the mouth, which only show skin
    # whose own texels it gets.
    front = (n[:, 2] > 0.3) & (c[:, 2] > 0.075) & (area > 2.0)
    lost = front & (owned < 0.3 * area)
    # The spherical projection of the sculpt itself lost 2.2 % of these (nose sides).
    assert lost.sum() < 0.004 * front.sum(), (lost.sum(), front.sum())


def test17_teeth_and_mouth_are_textured(meta):
    from PIL import Image

    parts = {p["name"]: p for p in meta["parts"]}
    for name in ("teeth_upper", "teeth_lower", "mouth_cavity"):
        assert "albedo" in parts[name]["textures"]
        pv, _, puv = read_obj(ASSET / f"{name}.obj")
        assert puv is not None and len(puv) == len(pv)
    teeth = np.asarray(Image.open(ASSET / "teeth_albedo.png").convert("RGB"), np.float32)
    mouth = np.asarray(Image.open(ASSET / "mouth_albedo.png").convert("RGB"), np.float32)
    flat = teeth.reshape(-1, 3)
    enamel = (flat.min(axis=1) > 190).mean()
    gum = ((flat[:, 0] > 150) & (flat[:, 1] < 140) & (flat[:, 0] - flat[:, 1] > 60)).mean()
    assert enamel > 0.05 and gum > 0.05, (enamel, gum)
    # Dark red inside the mouth, not black (texels the cavity covers: not the grey fill).
    m = mouth.reshape(-1, 3)
    m = m[m[:, 0] != m[:, 2]]
    assert len(m) > 0.5 * mouth.shape[0] * mouth.shape[1]
    assert m[:, 0].mean() > 80 and (m[:, 0] > m[:, 1] + 30).mean() > 0.95


def test18_lashes_rest_on_the_lid_margins(skin, meta):
    from pipeline.face import attach

    v = skin[0]
    parts = {p["name"]: p for p in meta["parts"]}
    sizes = {}
    for side in ("left", "right"):
        name = f"lashes_{side}"
        assert parts[name]["role"] == "lashes"
        lv, _, _ = read_obj(ASSET / f"{name}.obj")
        sizes[name] = len(lv)
        eye = meta["eyes"][side]
        c, r = np.array(eye["centre"]), eye["radius"]
        assert np.linalg.norm(lv - c, axis=1).min() > r + 0.001  # clear of the eyeball
    for b in attach.load(ASSET, sizes, len(v)):
        lv = read_obj(ASSET / f"{b.name}.obj")[0]
        # Bound at rest: the binding gives back the stored vertices.
        np.testing.assert_allclose(attach.pose(b, v[None])[0], lv, atol=3e-6)
        # Every strand's root lies on its skin triangle, near the lid's margin.
        roots = np.einsum("vk,vkj->vj", b.bary, v[b.skin_vertices])
        d, _ = cKDTree(v).query(roots)
        assert d.max() < 0.002


def test19_flip_slivers_rounds_flat_needles_and_leaves_bent_pairs():
    # A thin rhombus cut along its long diagonal: two needles of quality 0.1.
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.05, 0.0], [0.5, -0.05, 0.0]])
    f = np.array([[0, 1, 2], [1, 0, 3]])
    out = mesh.flip_slivers(p, f)
    assert sorted(sorted(t) for t in out.tolist()) == [[0, 2, 3], [1, 2, 3]]
    assert mesh.face_quality(p, out).min() > 1.2 * mesh.face_quality(p, f).min()
    assert (mesh.face_normals(p, out) @ mesh.face_normals(p, f).sum(0) > 0).all()  # same side
    # Folded 45 degrees along that diagonal, the pair is a ridge: the flip would move the
    # surface, so it is left alone.
    bent = p.copy()
    bent[3, 2] = 0.05
    np.testing.assert_array_equal(mesh.flip_slivers(bent, f), f)


def test20_skin_has_few_slivers(skin):
    v, f, _ = skin
    quality = mesh.face_quality(v, f)
    assert (quality < mesh.SLIVER_QUALITY).mean() < 0.01
    assert (quality < 0.1).mean() < 0.002


def test21_cotangent_laplacian_is_blind_to_triangulation_density():
    # A flat grid of right triangles, its columns crowded towards x = 0: a linear field is
    # harmonic on the plane, so the cotangent Laplacian of it is 0 at every interior
    # vertex, while the graph Laplacian pulls it towards the crowded side.
    xs = np.linspace(0.0, 1.0, 9) ** 2
    ys = np.linspace(0.0, 1.0, 7)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    p = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    idx = np.arange(gx.size).reshape(gx.shape)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)]).reshape(-1, 3)
    interior = idx[1:-1, 1:-1].ravel()
    field = 2.0 * p[:, 0] - 0.5 * p[:, 1]

    def laplacian(w):
        return np.asarray(w.sum(1)).ravel() * field - w @ field

    cot = mesh.cotangent_weights(p, f)
    assert (cot.data >= 0).all() and abs(cot - cot.T).max() < 1e-12
    np.testing.assert_allclose(laplacian(cot)[interior], 0.0, atol=1e-9)
    graph = mesh.vertex_adjacency(f, len(p))
    assert np.abs(laplacian(graph)[interior]).max() > 0.05


def test23_eased_ramp_is_c1_with_its_stated_slope():
    t = np.linspace(-0.1, 1.1, 24001)
    ease = groups_mod.LIP_SHARE_EASE
    r = groups_mod.eased_ramp(t, ease)
    assert r[t <= 0].max() == 0.0 and r[t >= 1].min() == 1.0
    slope = np.diff(r) / np.diff(t)
    assert slope.min() >= 0.0
    assert np.abs(np.diff(slope)).max() < 1e-3  # no jump in slope: C1
    assert slope.max() == pytest.approx(2.0 / (1.0 + ease[1] - ease[0]), rel=1e-3)
    # At the midline it bends less than smoothstep (3t^2 - 2t^3) does: its curvature
    # there folded the lips' meeting faces at AU 27.
    curvature = np.diff(slope[(t[1:] > 0.0) & (t[1:] < 0.1)]) / np.diff(t)[0]
    assert curvature.max() < 0.7 * 6.0


def test24_vertex_areas_share_out_the_surface():
    p = np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0], [2, 1, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    a = mesh.vertex_areas(p, f)
    np.testing.assert_allclose(a, [1 / 3, 2 / 3, 2 / 3, 1 / 3])
    assert a.sum() == pytest.approx(2.0)


def test22_jaw_group_is_stored_down_to_zero(groups):
    # The jaw turns its weights about a hinge up to 19 cm from the skin, where the 0.01
    # cut of MIN_WEIGHT was a 0.6 mm step: groups.UNCUT_GROUPS keep every weight above 0.
    w = np.array([0.0, 0.004, 0.02, 1.0], np.float32)
    out = groups_mod.groups_from_weights({"jaw": w, "brow_left": w})
    assert out["jaw"].tolist() == [1, 2, 3] and out["brow_left"].tolist() == [2, 3]
    np.testing.assert_array_equal(out["jaw.weights"], w[1:])
    # The committed asset was built so; the seed's zones still select by the cut.
    assert (groups["jaw.weights"] < groups_mod.MIN_WEIGHT).sum() > 100
    assert groups["brow_left.weights"].min() > groups_mod.MIN_WEIGHT


def test25_mouth_cavity_stays_inside_the_closed_head():
    # Under the lower lip the skin curves back to the cavity's rim: a lip raiser that drew
    # it back 0.2 mm showed the red wall through the skin. The walls keep their clearance.
    cv, _, _ = read_obj(ASSET / "mouth_cavity.obj")
    depth = -sculpt.head_sdf(cv.astype(np.float32), HeadParams(), mouth_open=False)
    # Vertices sit on the marching-cubes surface, a fraction of its 0.5 mm step off.
    assert depth.min() > sculpt.CAVITY_CLEARANCE - 0.0002, depth.min()


def _grid(n: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """A flat ``n`` x ``n`` vertex grid in z = 0, two faces per cell, wound toward +z."""
    xs, ys = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    p = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1)
    f = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i
            f += [(a, b, c), (a, c, d)]
    return p, np.array(f)


def _canonical(faces) -> list[tuple[int, ...]]:
    return sorted(tuple(np.roll(t, -int(np.argmin(t))).tolist()) for t in np.asarray(faces))


def test26_unfold_faces_drops_a_folded_valence_3_vertex():
    p, f = _grid()
    n = len(p)
    p = np.vstack([p, p[[6, 7, 12]].mean(axis=0)])  # split face (6, 7, 12) at its centre
    f = np.vstack(
        [np.delete(f, f.tolist().index([6, 7, 12]), axis=0), [[6, 7, n], [7, 12, n], [12, 6, n]]]
    )
    assert len(mesh.folded_faces(p, f)) == 0
    mid = p[[7, 12]].mean(axis=0)
    p[n] = mid + 0.2 * (mid - p[n])  # pushed across edge 7-12: face (7, 12, n) turns over
    assert mesh.folded_faces(p, f).tolist() == [len(f) - 2]
    v2, f2 = mesh.unfold_faces(p, f)
    np.testing.assert_array_equal(v2, p[:n])
    assert _canonical(f2) == _canonical(_grid()[1])


def test27_unfold_faces_flips_the_edge_a_vertex_crossed():
    p, f = _grid()
    mid = p[[7, 12]].mean(axis=0)  # vertex 6 (interior, valence 6) crosses the
    p[6] = mid + 0.15 * (mid - p[6])  # edge 7-12 of its face (6, 7, 12)
    folded = mesh.folded_faces(p, f)
    assert len(folded) == 1
    v2, f2 = mesh.unfold_faces(p, f)
    np.testing.assert_array_equal(v2, p)
    assert len(f2) == len(f) and len(mesh.folded_faces(v2, f2)) == 0
    assert (mesh.face_normals(v2, f2)[:, 2] > 0).all()
    assert len(mesh.nonmanifold_edges(f2)) == 0


def test28_skin_has_no_folded_faces(skin):
    # A face folded onto the far side of its neighbours turns its vertices' normals away
    # from the surface: a dark speck in every render (one sat beside the right nostril).
    v, f, _ = skin
    assert len(mesh.folded_faces(v, f)) == 0
