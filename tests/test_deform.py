"""Dr.Jit deformation against its numpy twin, and the seed's invariants."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import REPO, rng
from pipeline import config, deform, rig, timeline


@pytest.fixture(scope="module")
def happiness():
    cfg = config.load(REPO / "configs" / "happiness.yaml")
    return cfg, rig.build(cfg)


def random_case(n_vertices=3000, n_zones=4, n_frames=7, seed=0):
    r = rng(seed)
    rest = r.normal(scale=0.1, size=(n_vertices, 3)).astype(np.float32)
    masks = r.random((n_zones, n_vertices)) < 0.4
    basis = (r.normal(scale=0.01, size=(n_zones, n_vertices, 3)) * masks[..., None]).astype(np.float32)
    factors = r.random((n_frames, n_zones)).astype(np.float32)
    return rest, masks, basis, factors


def test_zones_drjit_equals_reference_random():
    rest, masks, basis, factors = random_case()
    factors[2, 1] = 0.0
    np.testing.assert_allclose(
        deform.zones(rest, masks, basis, factors),
        deform.zones_reference(rest, masks, basis, factors),
        atol=1e-6,
    )


def test_zones_drjit_equals_reference_on_head_asset(happiness):
    cfg, built = happiness
    factors = rng(1).random((6, len(built.channel_names))).astype(np.float32)
    factors[0] = 0.0
    args = (built.skin.positions, built.zone_masks, built.zone_basis)
    got = deform.zones(*args, factors)
    want = deform.zones_reference(*args, factors)
    assert np.abs(got - want).max() <= 1e-5
    # The timeline's own factors too (neutral -> apex -> neutral).
    seq = timeline.factors(cfg.keyframes, built.channel_names, cfg.n_frames, cfg.fps)
    assert np.abs(deform.zones(*args, seq) - deform.zones_reference(*args, seq)).max() <= 1e-5


def test_zero_factors_leave_the_rest_pose(happiness):
    _, built = happiness
    zero = np.zeros((2, len(built.channel_names)), np.float32)
    posed = deform.zones(built.skin.positions, built.zone_masks, built.zone_basis, zero)
    np.testing.assert_array_equal(posed[0], built.skin.positions)
    np.testing.assert_array_equal(posed[1], built.skin.positions)


def test_vertex_outside_every_zone_never_moves(happiness):
    _, built = happiness
    outside = ~built.zone_masks.any(0)
    assert outside.sum() > 0.5 * built.n_vertices
    factors = rng(2).random((5, len(built.channel_names))).astype(np.float32)
    posed = deform.zones(built.skin.positions, built.zone_masks, built.zone_basis, factors)
    np.testing.assert_array_equal(posed[:, outside], np.broadcast_to(built.skin.positions[outside], posed[:, outside].shape))


def test_apex_moves_zone_vertices(happiness):
    _, built = happiness
    ones = np.full((1, len(built.channel_names)), 0.5, np.float32)
    posed = deform.zones(built.skin.positions, built.zone_masks, built.zone_basis, ones)[0]
    moved = np.linalg.norm(posed - built.skin.positions, axis=1)
    for z, name in enumerate(built.channel_names):
        assert moved[built.zone_masks[z]].max() > 1e-3, name


def test_multi_zone_vertex_is_cf_weighted_mean():
    # Seed eq. 3.1 by hand on one vertex in two zones.
    rest = np.float32([[0.0, 0.0, 0.0]])
    masks = np.array([[True], [True]])
    basis = np.float32([[[1.0, 0.0, 0.0]], [[0.0, 2.0, 0.0]]])
    factors = np.float32([[0.2, 0.6]])
    v1, v2 = 0.2 * basis[0, 0], 0.6 * basis[1, 0]
    expected = (v1 * 0.2 + v2 * 0.6) / 0.8
    np.testing.assert_allclose(deform.zones(rest, masks, basis, factors)[0, 0], expected, atol=1e-7)
    np.testing.assert_allclose(deform.zones_reference(rest, masks, basis, factors)[0, 0], expected, atol=1e-7)


def test_frames_are_independent_of_order():
    rest, masks, basis, factors = random_case(seed=3)
    forward = deform.zones(rest, masks, basis, factors)
    backward = deform.zones(rest, masks, basis, factors[::-1])
    np.testing.assert_array_equal(forward, backward[::-1])
