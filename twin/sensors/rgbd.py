"""The Azure Kinect DK as the seed's rig uses it: colour 1280 × 720 and NFOV-unbinned depth,
delivered in the colour camera's geometry (uint16 millimetres, 0 = invalid).

Colour: nominal pinhole intrinsics from the spec sheet (90° × 59° FOV at 1280 × 720, principal
point at the centre, no distortion). The image comes from the same spectral renderer as the MS
camera: spectral radiance → CIE 1931 → linear sRGB, white-balanced on the day's global
horizontal irradiance (``twin.spectra.colour.rgb_weights``), an automatic exposure that puts
the mean luminance of the frame at 18 % grey, sRGB encoding, 8 bits.

Depth: the depth camera sits :data:`COLOR_T_DEPTH_TRANSLATION_M` from the colour camera
(32 mm to its left) and is tilted :data:`DEPTH_TILT_DEG` down, as on the real device. Rays are
cast from the colour camera; a pixel keeps its depth (the z of its point in the colour frame)
only if that point

* lies in the depth camera's hexagonal NFOV footprint (75° × 65°: in the depth camera's
  tangent plane |v| ≤ tan 32.5° and |u| ≤ tan 37.5°·(1 - |v|/(2 tan 32.5°)), a hexagon with
  its corners at the left and right),
* is within the working range 0.50-3.86 m along the depth camera's axis,
* is visible from the depth camera too (no occluder on the segment; time-of-flight needs its
  own line of sight),
* is not seen at grazing incidence from the depth camera (> ``grazing_limit_deg``),
* is not a mixed ("flying") pixel behind a depth edge: a 4-neighbour is nearer by more than
  :data:`EDGE_JUMP_REL` of the depth (the foreground keeps its outline).

Depth noise σ = ``depth_noise_mm_at_1m``·z² (z in m), seeded per frame. ``labels`` holds the
geom / organ / leaf ids of each colour pixel (``twin.sensors.labels``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from algorithms.blas import blas_single_threaded
from twin.config.schema import RGBDConfig
from twin.sensors.illumination import ChannelSet
from twin.sensors.noise import add_depth_noise, frame_rng
from twin.sensors.renderer import RenderResult, SpectralRenderer
from twin.types import CameraIntrinsics, Pose, RGBDFrame

if TYPE_CHECKING:
    import mujoco

COLOR_WIDTH, COLOR_HEIGHT = 1280, 720
COLOR_HFOV_DEG, COLOR_VFOV_DEG = 90.0, 59.0
"""Colour camera, 1280 × 720 mode: spec-sheet field of view [deg]."""
DEPTH_HFOV_DEG, DEPTH_VFOV_DEG = 75.0, 65.0
"""NFOV unbinned depth camera field of view [deg] (seed §2.1.1)."""
DEPTH_TILT_DEG = 6.0
"""The depth camera's optical axis points this far below the colour camera's [deg]."""
COLOR_T_DEPTH_TRANSLATION_M = (-0.032, -0.002, 0.004)
"""Depth camera origin in the colour camera frame [m] (nominal, ~32 mm beside it)."""
EDGE_JUMP_REL = 0.03
"""A neighbour whose depth differs by more than this fraction marks a depth edge [-]."""
AE_TARGET_LUMINANCE = 0.18
"""Automatic exposure: the frame's mean linear luminance is scaled to this value [-]."""
AE_GAIN_LIMITS = (1.0 / 16.0, 16.0)


def color_intrinsics() -> CameraIntrinsics:
    """Nominal colour intrinsics: 1280 × 720, 90° × 59° FOV, centred principal point."""
    fx = (COLOR_WIDTH / 2.0) / np.tan(np.radians(COLOR_HFOV_DEG / 2.0))
    fy = (COLOR_HEIGHT / 2.0) / np.tan(np.radians(COLOR_VFOV_DEG / 2.0))
    return CameraIntrinsics(COLOR_WIDTH, COLOR_HEIGHT, float(fx), float(fy),
                            (COLOR_WIDTH - 1) / 2.0, (COLOR_HEIGHT - 1) / 2.0)


def color_T_depth() -> Pose:
    """Nominal pose of the depth camera in the colour camera frame (OpenCV frames).

    Rotation about the colour x axis by -:data:`DEPTH_TILT_DEG`, so the depth camera's optical
    axis has a positive y (downward) component in the colour frame; translation
    :data:`COLOR_T_DEPTH_TRANSLATION_M`. Maps depth-frame points to colour-frame points.
    """
    a = np.radians(-DEPTH_TILT_DEG)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
    return Pose.from_rt(rot, np.array(COLOR_T_DEPTH_TRANSLATION_M))


def in_depth_footprint(points_depth: NDArray) -> NDArray[np.bool_]:
    """(N,) points (N, 3) of the depth camera frame inside its hexagonal NFOV footprint."""
    p = np.asarray(points_depth, dtype=np.float32)
    z = p[:, 2]
    ok = z > 0
    inv = np.float32(1.0) / np.where(ok, z, np.float32(1.0))
    u = np.abs(p[:, 0]) * inv
    v = np.abs(p[:, 1]) * inv
    a = np.float32(np.tan(np.radians(DEPTH_HFOV_DEG / 2.0)))
    b = np.float32(np.tan(np.radians(DEPTH_VFOV_DEG / 2.0)))
    return ok & (v <= b) & (u <= a * (np.float32(1.0) - v / (np.float32(2.0) * b)))


def depth_edges(z_m: NDArray, jump_rel: float = EDGE_JUMP_REL) -> NDArray[np.bool_]:
    """(H, W) flying pixels: a 4-neighbour is *nearer* by more than ``jump_rel`` × this
    pixel's depth.

    Across a depth discontinuity a time-of-flight pixel mixes the near and the far return;
    the mixed pixel is the one on the far side (its footprint straddles the foreground's
    silhouette), so the foreground keeps its outline and the background loses a one-pixel
    rim. Pixels beside a miss (sky) keep their depth: there is no second return to mix.
    """
    z = np.asarray(z_m, dtype=np.float32)
    finite = np.isfinite(z)
    zz = np.where(finite, z, np.float32(np.inf))
    tol = np.float32(jump_rel) * np.where(finite, z, np.float32(0.0))
    edge = np.zeros(z.shape, dtype=bool)
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis] = slice(1, None)
        b[axis] = slice(None, -1)
        ta, tb = tuple(a), tuple(b)
        with np.errstate(invalid="ignore"):
            edge[ta] |= (zz[ta] - zz[tb]) > tol[ta]  # the pixel after the step is farther
            edge[tb] |= (zz[tb] - zz[ta]) > tol[tb]  # the pixel before the step is farther
    return edge & finite


_SRGB_LUT: list[NDArray[np.uint8]] = []


def srgb8_from_linear(linear: NDArray) -> NDArray[np.uint8]:
    """(3, H, W) linear sRGB → (H, W, 3) uint8 with the sRGB transfer function.

    ``twin.spectra.colour`` (``linear_to_srgb`` then ``srgb_to_uint8``) evaluated once on a
    65536-step grid of [0, 1] and looked up: identical to the direct evaluation except where
    the 1/65535 input step straddles a code boundary (at most 1 code, in the darkest tones).
    """
    from twin.spectra.colour import linear_to_srgb, srgb_to_uint8

    if not _SRGB_LUT:
        _SRGB_LUT.append(srgb_to_uint8(linear_to_srgb(np.linspace(0.0, 1.0, 65536))))
    x = np.clip(np.moveaxis(np.asarray(linear, dtype=np.float32), 0, -1), 0.0, 1.0)
    idx = (x * np.float32(65535.0) + np.float32(0.5)).astype(np.uint16)
    return np.take(_SRGB_LUT[0], idx)


@dataclass(frozen=True)
class DepthValidity:
    """Why depth pixels are invalid (each (H, W) bool, True = that test passes)."""

    hit: NDArray[np.bool_]
    footprint: NDArray[np.bool_]
    in_range: NDArray[np.bool_]
    visible: NDArray[np.bool_]
    not_grazing: NDArray[np.bool_]
    not_edge: NDArray[np.bool_]

    @property
    def valid(self) -> NDArray[np.bool_]:
        return (self.hit & self.footprint & self.in_range & self.visible & self.not_grazing
                & self.not_edge)


class RGBDCamera:
    """The Kinect model over a :class:`SpectralRenderer` (see the module docstring)."""

    def __init__(self, renderer: SpectralRenderer, cfg: RGBDConfig | None = None, *,
                 seed: int = 0, noise: bool = True) -> None:
        from twin.spectra.colour import rgb_weights

        self.renderer = renderer
        self.cfg = cfg or RGBDConfig()
        if not self.cfg.depth_min_m < self.cfg.depth_max_m:
            raise ValueError(f"depth_min_m ({self.cfg.depth_min_m}) must be below depth_max_m "
                             f"({self.cfg.depth_max_m})")
        self.seed = int(seed)
        self.noise = bool(noise)
        self._intrinsics = color_intrinsics()
        self.color_T_depth = color_T_depth()
        illum = renderer.illumination
        white = illum.irradiance.global_horizontal
        self.channels = ChannelSet("rgbd/srgb", rgb_weights(white, illum.wavelengths_nm))

    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def depth_validity(self, res: RenderResult) -> DepthValidity:
        """The per-pixel depth tests of the module docstring for a colour render."""
        h, w = self._intrinsics.height, self._intrinsics.width
        hits = res.hits
        hit = hits.hit
        world_T_depth = res.world_T_cam @ self.color_T_depth
        o = world_T_depth.translation.astype(np.float32)
        rel = hits.points - o  # from the depth camera to each point, world frame
        p_depth = rel @ world_T_depth.rotation.astype(np.float32)  # = R^T (p - o), row form
        footprint = in_depth_footprint(p_depth) & hit
        z_d = p_depth[:, 2]
        in_range = (z_d >= np.float32(self.cfg.depth_min_m)) & (z_d <= np.float32(
            self.cfg.depth_max_m))
        dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        dist = np.where(dist > 0, dist, np.float32(1.0))
        cos_inc = np.abs(np.einsum("ij,ij->i", hits.face_normal, rel)) / dist
        not_grazing = cos_inc >= np.float32(np.cos(np.radians(self.cfg.grazing_limit_deg)))
        # line of sight from the depth camera: segments from 'near' in front of it to 1 mm
        # short of the point
        cand = np.nonzero(footprint & in_range & not_grazing)[0]
        visible = np.zeros(h * w, dtype=bool)
        if cand.size:
            near = np.float32(self.renderer.options.near_m)
            rc = np.take(rel, cand, axis=0)
            inv = (np.float32(1.0) / np.take(dist, cand))[:, None]
            start = rc * (near * inv)
            start += o
            seg = rc * (np.float32(1.0) - (near + np.float32(1e-3)) * inv)
            caster = self.renderer.caster
            mask = caster.moving_mask_from_point(o, world_T_depth.rotation[:, 2], rc, float(near))
            visible[cand] = ~caster.occluded(start, seg, tfar=1.0, moving_mask=mask)
        not_edge = ~depth_edges(res.depth_m)
        shape = (h, w)
        return DepthValidity(hit.reshape(shape), footprint.reshape(shape),
                             in_range.reshape(shape), visible.reshape(shape),
                             not_grazing.reshape(shape), not_edge)

    def colour(self, res: RenderResult) -> NDArray[np.uint8]:
        """(H, W, 3) uint8 sRGB of a colour render, with the automatic exposure."""
        lin = res.radiance
        lum = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
        mean = float(np.mean(np.clip(lum, 0.0, None)))
        lo, hi = AE_GAIN_LIMITS
        gain = float(np.clip(AE_TARGET_LUMINANCE / mean, lo, hi)) if mean > 0 else hi
        return srgb8_from_linear(lin * np.float32(gain))

    def capture(self, data: mujoco.MjData, world_T_cam: Pose, *, frame_index: int = 0,
                stamp_s: float = 0.0, irradiance_scale: float = 1.0) -> RGBDFrame:
        """Render colour and depth from ``world_T_cam`` (the colour camera's OpenCV frame)."""
        with blas_single_threaded():
            return self._capture(data, world_T_cam, frame_index, stamp_s, irradiance_scale)

    def _capture(self, data: mujoco.MjData, world_T_cam: Pose, frame_index: int,
                 stamp_s: float, irradiance_scale: float) -> RGBDFrame:
        res = self.renderer.render(data, world_T_cam, self._intrinsics, self.channels,
                                   irradiance_scale=irradiance_scale)
        rgb = self.colour(res)
        validity = self.depth_validity(res)
        valid = validity.valid
        z = res.depth_m[valid].astype(np.float64)
        if self.noise and self.cfg.depth_noise_mm_at_1m > 0:
            rng = frame_rng(self.seed, frame_index, "rgbd/depth")
            z = add_depth_noise(z, self.cfg.depth_noise_mm_at_1m, rng)
        depth_mm = np.zeros(valid.shape, dtype=np.uint16)
        depth_mm[valid] = np.clip(np.rint(z * 1e3), 1, 65535).astype(np.uint16)
        base_T_cam = self.renderer.scene.world_T_base.inverse() @ world_T_cam
        return RGBDFrame(rgb=rgb, depth_mm=depth_mm, intrinsics=self._intrinsics,
                         base_T_cam=base_T_cam, stamp_s=float(stamp_s), labels=res.labels)
