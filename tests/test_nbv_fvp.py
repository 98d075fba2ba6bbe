"""Fixed viewpoints on the AABB faces (seed §2.1.2 Step 1)."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.nbv import AABB_FACES, aabb, fixed_viewpoints

LO = np.array([0.2, -0.3, 0.05])
HI = np.array([0.6, 0.5, 0.35])


def _box_cloud() -> np.ndarray:
    rng = np.random.default_rng(5)
    pts = LO + rng.random((3000, 3)) * (HI - LO)
    return np.vstack([pts, LO, HI])  # the corners make the AABB exact


def test_aabb_of_box_cloud() -> None:
    lo, hi = aabb(_box_cloud())
    np.testing.assert_array_equal(lo, LO)
    np.testing.assert_array_equal(hi, HI)


@pytest.mark.parametrize("sight", [0.5, 0.3])
def test_five_faces_positions_and_axes(sight: float) -> None:
    views = fixed_viewpoints(_box_cloud(), sight_distance_m=sight)
    assert [v.label for v in views] == ["+x", "-x", "+y", "-y", "+z"]
    centre, size = 0.5 * (LO + HI), HI - LO
    for v, (label, normal) in zip(views, AABB_FACES, strict=False):
        n = np.asarray(normal)
        k = int(np.argmax(np.abs(n)))
        face_centre = centre + 0.5 * size[k] * n
        assert v.kind == "fvp" and v.label == label and v.part_id is None
        np.testing.assert_allclose(v.target, face_centre, atol=1e-12)
        np.testing.assert_allclose(v.position, face_centre + sight * n, atol=1e-12)
        # z axis looks straight at the face centre, perpendicular to the face.
        np.testing.assert_allclose(v.optical_axis, -n, atol=1e-12)
        r = v.pose[:3, :3]
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        assert v.score == pytest.approx(float(np.prod(np.delete(size, k))))
    # Seed's rule on the hemisphere about +z: side views on the rim have x = down,
    # the top view on the pole has x = base x.
    for v in views[:4]:
        np.testing.assert_allclose(v.pose[:3, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(views[4].pose[:3, 0], [1, 0, 0], atol=1e-12)


def test_bottom_face_on_request() -> None:
    views = fixed_viewpoints(_box_cloud(), include_bottom=True)
    assert len(views) == 6
    bottom = views[-1]
    assert bottom.label == "-z"
    np.testing.assert_allclose(bottom.optical_axis, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(bottom.position[2], LO[2] - 0.5)
    np.testing.assert_allclose(np.linalg.det(bottom.pose[:3, :3]), 1.0)


def test_single_point_and_bad_input() -> None:
    views = fixed_viewpoints(np.array([[0.1, 0.2, 0.3]]))
    assert len(views) == 5
    for v in views:
        assert v.sight_distance_m == pytest.approx(0.5)
        assert v.score == 0.0
    with pytest.raises(ValueError, match="empty cloud"):
        fixed_viewpoints(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="finite"):
        fixed_viewpoints(np.array([[0.0, np.inf, 0.0]]))
    with pytest.raises(ValueError, match="sight_distance_m"):
        fixed_viewpoints(_box_cloud(), sight_distance_m=0.0)
