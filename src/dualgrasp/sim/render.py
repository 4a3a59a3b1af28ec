"""Renderer of the simulated Baxter left hand camera for planar scenes (see scene.py).

Pipeline per frame (OpenCV throughout; rendering uses the TRUE calibration):

0. Once per camera: the ideal (undistorted, same K) position of every raw pixel centre, the
   plumb_bob model inverted by Newton's method (:func:`ideal_pixel_map`).
1. **Table**: the table plane by homography, composed with that map: each raw pixel's ideal
   position through the inverse table homography gives its texel of the procedural texture;
   one ``cv2.remap`` (past the table's edge: the floor colour). Homography and distortion are
   applied in one resampling.
2. **Free markers** (on the table), then each **bar** far to near (painter's order): its
   silhouette (convex hull of the projected box, in a darker shade: *the visible sides are
   approximate*, one flat shade, and a bar in front hides what is behind only through this
   painter's order), its top face (anti-aliased polygons whose edges are subdivided and
   distorted), and its markers; then the **gripper markers** (``gripper_markers`` of the scene,
   at the gripper poses :meth:`SceneRenderer.render` is given: nearer the camera than the table
   and the bars in every use, so drawn after them; only the printed marker with its white quiet
   zone, not the gripper; a marker seen from behind is not drawn).
3. **Markers**, by homography with supersampling and area filtering: for ``supersample`` x
   ``supersample`` sub-pixels of the marker's region, the ideal position (the map, enlarged
   bilinearly), the texel through the inverse plane homography, a bilinear texture sample
   (texture pyramid level of about 3 sub-pixels per texel), then ``cv2.INTER_AREA`` averaging
   and premultiplied-alpha compositing. Marker corners land within ~0.02 px of the projected
   truth (test_render.py).
4. The hand cut-out (its pixel position is given in the raw image) is pasted.
5. Image formation (:class:`ImageFormer`, the scene's ``camera`` keys): optical blur (Gaussian
   ``blur_sigma``, with ``focus_distance`` a defocus that varies with each pixel's depth),
   motion blur when :meth:`SceneRenderer.render` is given a camera twist (each pixel smeared
   along the image motion of the scene over ``exposure_time``), lighting (gain field: gain,
   gradient, vignetting, highlight spot; offset) times the exposure gain (fixed, or the
   auto-exposure controller's state), the sensor (shot + read noise per channel, clip at 255,
   tone curve ``gamma``) when those keys are set, Gaussian noise ``noise_sigma`` (a seeded
   tile, windowed per frame, see :meth:`ImageFormer.expose`), JPEG compression. Without a
   twist and with a fixed exposure a frame is a pure function of (scene, pose, seed, frame
   index); the defaults of the new keys leave a render as it was before them.

Stages 1-4 are cached for an unchanged camera, object and gripper pose (a static camera only pays
for stage 5). Pixel convention: the centre of the top-left pixel is (0, 0), as in OpenCV and
camera.py. Pure module: no rospy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np

from dualgrasp.perception.camera import CameraModel
from dualgrasp.perception.markers import marker_image
from dualgrasp.robot.spec import SIDES
from dualgrasp.sim.scene import BarObject, ImageFormation, MarkerSpec, Scene, Table
from dualgrasp.transforms import compose, invert_transform
from dualgrasp.validation import check_finite_array, check_transform

__all__ = ["SceneRenderer", "ImageFormer", "ExposureState", "table_texture", "ideal_pixel_map", "plane_depth",
           "image_motion"]

_MIN_Z_M = 1e-3            # planes closer than this to the camera plane are not drawn
_SIDE_SHADE = 0.6          # bar sides are drawn at this fraction of the top colour
_POLY_SHIFT = 4            # fractional bits of polygon vertices (1/16 px)
_EDGE_STEP_PX = 8.0        # polygon edges are subdivided every this many ideal pixels
_TEXEL_LEVELS = (4, 5, 6, 7, 8, 10, 12, 14, 16, 20, 24, 32, 48, 64)  # texels per code cell (pyramid)
_TEXEL_SUBPIXELS = 3.0     # marker texel size in sub-pixels (see SceneRenderer._texture)
_NOISE_PAD = 64            # noise tile margin [px]: 64 x 64 window offsets per frame
_FAR_M = 100.0             # depth [m] of pixels that see no surface of the scene (past the horizon)
_DEFOCUS_STEP_PX = 0.1     # blur sigma steps between the levels a depth-varying blur blends
_DEFOCUS_LEVELS = 8        # at most this many blurred copies per frame
_MOTION_SAMPLES_MAX = 48   # at most this many samples along a pixel's motion during the exposure


# ---------------------------------------------------------------------------- textures
def _smooth_noise(rng: np.random.Generator, shape: Tuple[int, int], cells: Tuple[int, int]) -> np.ndarray:
    """Band-limited noise in [-1, 1]: random values on a coarse grid, bicubically enlarged."""
    coarse = rng.uniform(-1.0, 1.0, size=(cells[0] + 3, cells[1] + 3)).astype(np.float32)
    big = cv2.resize(coarse, (shape[1] + 2 * shape[1] // cells[1], shape[0] + 2 * shape[0] // cells[0]),
                     interpolation=cv2.INTER_CUBIC)
    oy, ox = shape[0] // cells[0], shape[1] // cells[1]
    return np.clip(big[oy:oy + shape[0], ox:ox + shape[1]], -1.0, 1.0)


def table_texture(table: Table) -> np.ndarray:
    """Procedural BGR texture of the table top, seeded by ``table.texture_seed``.

    Columns follow base +x and rows base -y (the texture as seen from above, +x to the right).
    "wood": grain lines along +x whose phase wanders (low-frequency noise) plus fine fibres;
    "noise": blotches at two scales. Returns (rows, cols, 3) uint8.
    """
    cols = max(8, int(round(table.size[0] / table.texel)))
    rows = max(8, int(round(table.size[1] / table.texel)))
    rng = np.random.default_rng(table.texture_seed)
    if table.texture == "wood":
        y = np.arange(rows, dtype=np.float32)[:, None] * table.texel
        wander = _smooth_noise(rng, (rows, cols), (6, 3)) * 0.02          # metres of phase drift
        grain = np.sin(2.0 * np.pi * (y + wander) / 0.012)                  # 12 mm grain spacing
        rings = np.sin(2.0 * np.pi * (y + 3.0 * wander) / 0.07)             # broad bands
        fibres = _smooth_noise(rng, (rows, cols), (rows // 2, max(2, cols // 40)))
        pattern = 0.45 * grain + 0.35 * rings + 0.2 * fibres
    else:
        pattern = 0.6 * _smooth_noise(rng, (rows, cols), (8, 8)) + 0.4 * _smooth_noise(rng, (rows, cols), (40, 40))
    base = np.asarray(table.color, np.float32)
    tint = np.array([1.1, 1.0, 0.9], np.float32)   # darker grain is slightly redder, like wood
    tex = base[None, None, :] * (1.0 + table.contrast * pattern[:, :, None] * tint[None, None, :])
    return np.clip(tex, 0, 255).astype(np.uint8)


def _marker_texture(marker: MarkerSpec, cell_px: int) -> np.ndarray:
    """BGRA texture of a marker with its quiet zone (alpha 255 over the whole printed square)."""
    mono = marker_image(marker.family, marker.id, cell_px=cell_px, quiet_zone_cells=marker.quiet_zone_cells)
    return cv2.merge([mono, mono, mono, np.full_like(mono, 255)])


# ---------------------------------------------------------------------------- geometry
def ideal_pixel_map(model: CameraModel) -> np.ndarray:
    """(H, W, 2) float32: the ideal (undistorted, same K) position of every raw pixel centre
    (plumb_bob of ``model`` inverted by Newton's method). Built once per camera model and
    cached (read-only array)."""
    key = (model.K.tobytes(), model.D.tobytes(), model.width, model.height)
    if key not in _IDEAL_MAPS:
        u, v = np.meshgrid(np.arange(model.width, dtype=np.float64), np.arange(model.height, dtype=np.float64))
        uv = np.column_stack([u.ravel(), v.ravel()])
        m = model.undistort_pixels(uv).reshape(model.height, model.width, 2).astype(np.float32)
        m.setflags(write=False)
        if len(_IDEAL_MAPS) >= _MAX_CACHED_MAPS:
            _IDEAL_MAPS.pop(next(iter(_IDEAL_MAPS)))
        _IDEAL_MAPS[key] = m
    return _IDEAL_MAPS[key]


_IDEAL_MAPS: Dict[tuple, np.ndarray] = {}
_MAX_CACHED_MAPS = 4       # 8 MB each at 1280x800


def _texture_to_patch(w_m: float, h_m: float, tex_w: int, tex_h: int) -> np.ndarray:
    """3x3 map from texel (col, row) to patch-plane (x, y) [m]; the texture spans the patch
    (w_m x h_m, centred), column 0 at x = -w/2, row 0 at y = +h/2, texel centres at integers."""
    sx, sy = w_m / tex_w, h_m / tex_h
    return np.array([[sx, 0.0, 0.5 * sx - w_m / 2.0], [0.0, -sy, h_m / 2.0 - 0.5 * sy], [0.0, 0.0, 1.0]])


class SceneRenderer:
    """Renders a :class:`~dualgrasp.sim.scene.Scene` through the scene's TRUE camera calibration.

    Args:
        scene: the scene.
        supersample: linear supersampling factor of marker regions (>= 1; 4 = 16 samples/pixel).
    """

    def __init__(self, scene: Scene, supersample: int = 4):
        if int(supersample) < 1:
            raise ValueError(f"supersample must be >= 1, got {supersample}")
        self.scene = scene
        self.s = int(supersample)
        self.model = scene.camera.true_model
        self._ideal_map = ideal_pixel_map(self.model)
        self._ideal_points = self._ideal_map.reshape(-1, 1, 2)
        self._table_tex = table_texture(scene.table)
        self._marker_tex: Dict[tuple, np.ndarray] = {}  # (family, id, texels per cell) -> BGRA
        self._T_obj_marker = {
            (m.family, m.id): compose(invert_transform(o.T_base_object), m.T_base_marker)
            for o in scene.objects for m in o.markers
        }
        cam = scene.camera
        self.former = ImageFormer(cam.formation, cam.blur_sigma, cam.noise_sigma, self.model, self._ideal_map,
                                  self._gain_field(), scene.lighting.offset)
        self._hand = self._prepare_hand() if scene.hand is not None else None
        self._cache_key = None
        self._cache_img = None
        self._depth_key = None
        self._depth = None
        #: the auto-exposure state render() uses when it is given none (camera.exposure: auto)
        self.exposure = self.exposure_state()

    # ------------------------------------------------------------------ public
    @property
    def hand_truth(self) -> Optional[dict]:
        """Hand centre (u, v) and box [u_min, v_min, u_max, v_max] in raw image pixels, or None."""
        return None if self._hand is None else dict(self._hand["truth"])

    def render(self, T_base_camera=None, frame_index: int = 0, seed: Optional[int] = None,
               object_poses: Optional[Mapping[str, np.ndarray]] = None, camera_twist: Optional[Sequence[float]] = None,
               exposure: Optional[ExposureState] = None, hand: bool = True,
               gripper_poses: Optional[Mapping[str, np.ndarray]] = None) -> np.ndarray:
        """One raw camera frame (H, W, 3) uint8 BGR.

        Args:
            T_base_camera: (4, 4) pose of the optical frame in base; default the scene's.
            frame_index: frame number (selects the noise; same index + seed = same image).
            seed: noise seed; default the scene's.
            object_poses: optional {object name: T_base_object (4, 4)} overriding the scene's
                poses (objects carried by the grippers); markers move with their object.
            camera_twist: optional (vx, vy, vz, wx, wy, wz) [m/s, rad/s], the camera's velocity
                in its optical frame during the exposure (the arm moving): motion blur over
                the scene's ``camera.exposure_time``. None or zero: a still camera.
            exposure: with ``camera.exposure: auto``, the auto-exposure state this frame is
                exposed with and that is moved after it (:meth:`exposure_state`; default the
                renderer's own :attr:`exposure`). Ignored with a fixed exposure gain.
            hand: whether the scene's hand is in this frame (False: the operator withdrew it,
                dualgrasp.sim.operator); no effect in a scene without one.
            gripper_poses: optional {side: T_base_gripper (4, 4)}, the TRUE pose of the frame
                ``<side>_gripper`` in base: the scene's gripper markers of that side are drawn at
                ``T_base_gripper @ T_gripper_marker``; a side not given has its markers left out
                (no effect in a scene without gripper markers). The motion blur of a moving
                camera treats them as still in base.
        Raises:
            ValueError: a pose is not a rigid transform, an unknown object name or side, a twist
                that is not 6 finite numbers.
        """
        T = (self.scene.camera.T_base_camera if T_base_camera is None
             else check_transform(T_base_camera, "T_base_camera"))
        poses = self._object_poses(object_poses)
        grippers = self._gripper_poses(gripper_poses)
        key = self._geometry_key(T, poses, grippers)
        if key != self._cache_key:
            self._cache_img = self._render_geometry(T, poses, grippers)
            self._cache_key = key
        img = self._cache_img
        if self._hand is not None and hand:
            img = self._paste_hand(img.copy())
        moving = camera_twist is not None and np.any(check_finite_array(camera_twist, "camera_twist", shape=(6,)))
        depth = self.depth_map(T, object_poses, gripper_poses) if (moving or self.former.needs_depth) else None
        img = self.former.blur(img, depth)
        if moving:
            img = self.former.motion_blur(img, depth, camera_twist)
        formation = self.scene.camera.formation
        state = None
        if formation.exposure is None:
            state = self.exposure if exposure is None else exposure
        gain = formation.exposure if state is None else state.gain
        out = self.former.expose(img, frame_index, self.scene.seed if seed is None else int(seed), gain)
        if state is not None:
            state.update(float(np.mean(cv2.mean(out)[:out.shape[2] if out.ndim == 3 else 1])),
                         formation.auto_exposure)
        return self.former.compress(out)

    # ------------------------------------------------------------------ geometry stages
    def _object_poses(self, object_poses) -> Dict[str, np.ndarray]:
        poses = {o.name: o.T_base_object for o in self.scene.objects}
        for name, T in (object_poses or {}).items():
            if name not in poses:
                raise ValueError(f"object_poses: unknown object {name!r}; known: {sorted(poses)}")
            poses[name] = check_transform(T, f"object_poses[{name!r}]")
        return poses

    def _gripper_poses(self, gripper_poses) -> Dict[str, np.ndarray]:
        """{side: T_base_gripper} of the sides given that carry a gripper marker (checked)."""
        carried = {g.side for g in self.scene.gripper_markers}
        out = {}
        for side, T in (gripper_poses or {}).items():
            if side not in SIDES:
                raise ValueError(f"gripper_poses: unknown side {side!r}; known: {list(SIDES)}")
            T = check_transform(T, f"gripper_poses[{side!r}]")
            if side in carried:
                out[side] = T
        return out

    @staticmethod
    def _geometry_key(T: np.ndarray, poses: Dict[str, np.ndarray], grippers: Dict[str, np.ndarray]) -> tuple:
        """Cache key of the geometry stages (and the depth map): every pose they depend on."""
        return (T.tobytes(), tuple(sorted((k, v.tobytes()) for k, v in poses.items())),
                tuple(sorted((k, v.tobytes()) for k, v in grippers.items())))

    def _placed_gripper_markers(self, grippers: Dict[str, np.ndarray]):
        """The scene's gripper markers of the sides in ``grippers``, placed (MarkerSpec in base)."""
        return [g.placed(grippers[g.side]) for g in self.scene.gripper_markers if g.side in grippers]

    def _render_geometry(self, T_base_camera: np.ndarray, poses: Dict[str, np.ndarray],
                         grippers: Optional[Dict[str, np.ndarray]] = None) -> np.ndarray:
        """The raw image before hand, blur and photometry: the table, free markers, then bars
        far to near with their markers, then the markers on the grippers posed in ``grippers``."""
        T_cam_base = invert_transform(T_base_camera)
        img = self._draw_table(T_cam_base)
        for m in self.scene.free_markers:
            self._draw_marker(img, compose(T_cam_base, m.T_base_marker), m)
        order = sorted(self.scene.objects, key=lambda o: -np.linalg.norm((T_cam_base @ poses[o.name])[:3, 3]))
        for obj in order:
            T_cam_obj = compose(T_cam_base, poses[obj.name])
            self._draw_bar(img, T_cam_obj, obj)
            for m in obj.markers:
                self._draw_marker(img, T_cam_obj @ self._T_obj_marker[(m.family, m.id)], m)
        for m in self._placed_gripper_markers(grippers or {}):
            T_cam_marker = compose(T_cam_base, m.T_base_marker)
            if _faces_camera(T_cam_marker):
                self._draw_marker(img, T_cam_marker, m)
        return img

    def _plane_homography(self, T_cam_patch: np.ndarray, A_tex: np.ndarray, K: np.ndarray) -> np.ndarray:
        """Texel -> pixel homography (camera matrix K) of a texture on the patch's z = 0 plane."""
        Rt = np.column_stack([T_cam_patch[:3, 0], T_cam_patch[:3, 1], T_cam_patch[:3, 3]])
        return K @ Rt @ A_tex

    def _draw_table(self, T_cam_base: np.ndarray) -> np.ndarray:
        """The table texture seen through the lens: each raw pixel's ideal position (the
        precomputed map) through the inverse table homography gives its texel; one remap."""
        table = self.scene.table
        T_base_table = np.eye(4)
        T_base_table[:3, 3] = [table.center[0], table.center[1], table.z]
        T_cam_table = T_cam_base @ T_base_table
        rows, cols = self._table_tex.shape[:2]
        H = self._plane_homography(T_cam_table, _texture_to_patch(table.size[0], table.size[1], cols, rows),
                                   self.model.K)
        Hinv = cv2.invert(H, flags=cv2.DECOMP_LU)[1]   # (numpy's BLAS call costs ms under load)
        texels = cv2.perspectiveTransform(self._ideal_points, Hinv).reshape(self._ideal_map.shape)
        img = cv2.remap(self._table_tex, texels, None, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=table.floor_color)
        self._mask_above_horizon(img, T_cam_table)
        return img

    def _mask_above_horizon(self, img: np.ndarray, T_cam_table: np.ndarray) -> None:
        """Paint pixels whose ray does not hit the table plane in front of the camera (a
        tilted camera seeing the horizon) with the floor colour; the homography maps them
        to garbage otherwise."""
        n = T_cam_table[:3, 2]                       # plane normal (up) in the camera frame
        K = self.model.K
        # n . ray(x, y) = a x + b y + c for ideal pixels (x, y): linear, so the image border
        # (whose ideal image bounds the ideal map) decides whether any pixel fails
        a, b = n[0] / K[0, 0], n[1] / K[1, 1]
        c = n[2] - a * K[0, 2] - b * K[1, 2]
        m = self._ideal_map
        border = np.concatenate([m[0], m[-1], m[:, 0], m[:, -1]])
        if np.all(a * border[:, 0] + b * border[:, 1] + c < -1e-3):
            return
        img[(a * m[:, :, 0] + b * m[:, :, 1] + c) >= -1e-3] = self.scene.table.floor_color

    def _raw_polygon(self, P_cam: np.ndarray) -> Optional[np.ndarray]:
        """Raw (distorted) pixels of a convex polygon given by 3-D vertices in the camera frame:
        the ideal-image convex hull with its edges subdivided (straight lines bend under
        distortion) and mapped through the true lens. None when behind the camera."""
        if np.any(P_cam[:, 2] <= _MIN_Z_M):
            return None
        p = P_cam @ self.model.K.T
        ideal = p[:, :2] / p[:, 2:3]
        hull = cv2.convexHull(ideal.astype(np.float32)).reshape(-1, 2).astype(np.float64)
        dense = []
        for a, b in zip(hull, np.roll(hull, -1, axis=0)):
            n = max(1, int(np.linalg.norm(b - a) / _EDGE_STEP_PX))
            t = np.arange(n)[:, None] / n
            dense.append(a + t * (b - a))
        return self.model.distort_pixels(np.vstack(dense))

    def _fill(self, img: np.ndarray, pts: Optional[np.ndarray], color) -> None:
        if pts is None:
            return
        fixed = np.round(pts * (1 << _POLY_SHIFT)).astype(np.int32).reshape(1, -1, 2)
        cv2.fillPoly(img, fixed, tuple(int(c) for c in color), lineType=cv2.LINE_AA, shift=_POLY_SHIFT)

    def _draw_bar(self, img: np.ndarray, T_cam_obj: np.ndarray, obj: BarObject) -> None:
        hl, hw = obj.length / 2.0, obj.width / 2.0
        xy = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
        local = np.vstack([np.column_stack([xy, np.zeros(4)]), np.column_stack([xy, -obj.height * np.ones(4)])])
        P = local @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3]
        # silhouette (visible sides, one shade: approximate), then the top face over it
        self._fill(img, self._raw_polygon(P), [c * _SIDE_SHADE for c in obj.color])
        self._fill(img, self._raw_polygon(P[:4]), obj.color)

    def _texture(self, marker: MarkerSpec, subpixels_per_cell: float) -> np.ndarray:
        """The marker's BGRA texture whose texel spans about _TEXEL_SUBPIXELS sub-pixels (a
        pyramid level): bilinear sampling then spreads each edge over ~0.75 px, a pre-filter
        that the s x s box average resolves without bias (texel = 1 sub-pixel leaves 0.03 px
        errors on axis-aligned edges at s = 4; measured in test_render.py). Built on first use."""
        wanted = subpixels_per_cell / _TEXEL_SUBPIXELS
        level = next((c for c in _TEXEL_LEVELS if c >= wanted), _TEXEL_LEVELS[-1])
        key = (marker.family, marker.id, level)
        if key not in self._marker_tex:
            self._marker_tex[key] = _marker_texture(marker, level)
        return self._marker_tex[key]

    def _ideal_subpixels(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """Ideal positions of the s x s sub-pixel centres (x0 - 0.5 + (j + 0.5) / s, ...) of raw
        pixels [x0, x1) x [y0, y1): the map enlarged bilinearly by s (cv2.resize puts the
        destination centres exactly there), from one pixel of margin so that the border
        sub-pixels interpolate instead of clamping."""
        s, m = self.s, self._ideal_map
        H, W = m.shape[:2]
        mx0, my0, mx1, my1 = max(x0 - 1, 0), max(y0 - 1, 0), min(x1 + 1, W), min(y1 + 1, H)
        big = cv2.resize(m[my0:my1, mx0:mx1], ((mx1 - mx0) * s, (my1 - my0) * s), interpolation=cv2.INTER_LINEAR)
        ox, oy = (x0 - mx0) * s, (y0 - my0) * s
        return big[oy:oy + (y1 - y0) * s, ox:ox + (x1 - x0) * s]

    def _draw_marker(self, img: np.ndarray, T_cam_marker: np.ndarray, marker: MarkerSpec) -> None:
        """Composite a marker into the raw image with supersampling and area filtering.

        For each of s x s sub-pixels of the marker's region its ideal position comes from the
        distortion map (bilinear between pixel centres: the map is smooth), then its texel
        through the inverse plane homography; the texture is sampled there (bilinear, from a
        texture finer than the sub-pixels), and the sub-pixels are averaged (INTER_AREA)."""
        size = marker.outer_size
        h = size / 2.0
        P = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]) @ T_cam_marker[:3, :3].T + T_cam_marker[:3, 3]
        if np.any(P[:, 2] <= _MIN_Z_M):
            return
        px = self._raw_polygon(P)
        W, H = self.model.width, self.model.height
        x0 = max(int(math.floor(px[:, 0].min())) - 1, 0)
        y0 = max(int(math.floor(px[:, 1].min())) - 1, 0)
        x1 = min(int(math.ceil(px[:, 0].max())) + 2, W)
        y1 = min(int(math.ceil(px[:, 1].max())) + 2, H)
        if x1 <= x0 or y1 <= y0:
            return
        rw, rh, s = x1 - x0, y1 - y0, self.s
        cells = marker.cells + 2 * marker.quiet_zone_cells
        corners = self.model.project(P)
        edge_px = float(np.max(np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)))
        tex = self._texture(marker, edge_px * s / cells)
        ideal = self._ideal_subpixels(x0, y0, x1, y1)
        H_tex = self._plane_homography(T_cam_marker, _texture_to_patch(size, size, tex.shape[1], tex.shape[0]),
                                       self.model.K)
        Hinv = cv2.invert(H_tex, flags=cv2.DECOMP_LU)[1]
        texels = cv2.perspectiveTransform(ideal.reshape(-1, 1, 2), Hinv).reshape(ideal.shape)
        warped = cv2.remap(tex, texels, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                           borderValue=(0, 0, 0, 0))
        small = cv2.resize(warped, (rw, rh), interpolation=cv2.INTER_AREA) if s > 1 else warped
        small = small.astype(np.float32)
        alpha = small[:, :, 3:4] / 255.0
        roi = img[y0:y1, x0:x1]
        # premultiplied alpha: the texture's colour was averaged with the transparent border
        roi[:] = np.clip(roi.astype(np.float32) * (1.0 - alpha) + small[:, :, :3] + 0.5, 0, 255).astype(np.uint8)

    # ------------------------------------------------------------------ hand
    def _prepare_hand(self) -> dict:
        hand = self.scene.hand
        rgba = cv2.imread(hand.image_path, cv2.IMREAD_UNCHANGED)
        if rgba is None or rgba.ndim != 3 or rgba.shape[2] != 4:
            raise ValueError(f"hand image {hand.image_path} must be an RGBA PNG")
        M = cv2.getRotationMatrix2D(tuple(float(c) for c in hand.center_px), math.degrees(hand.rotation), hand.scale)
        M[:, 2] += np.asarray(hand.pixel) - np.asarray(hand.center_px)
        h, w = rgba.shape[:2]
        corners = np.array([[-0.5, -0.5, 1], [w - 0.5, -0.5, 1], [w - 0.5, h - 0.5, 1], [-0.5, h - 0.5, 1]]) @ M.T
        W, Hh = self.model.width, self.model.height
        x0, y0 = max(int(math.floor(corners[:, 0].min())), 0), max(int(math.floor(corners[:, 1].min())), 0)
        x1, y1 = min(int(math.ceil(corners[:, 0].max())) + 1, W), min(int(math.ceil(corners[:, 1].max())) + 1, Hh)
        truth = {"center_px": [float(hand.pixel[0]), float(hand.pixel[1])], "box_px": None,
                 "scale": hand.scale, "rotation": hand.rotation, "over_object": hand.over_object,
                 "image": hand.image_path}
        if x1 <= x0 or y1 <= y0:
            return {"roi": None, "truth": truth}
        M_roi = M.copy()
        M_roi[:, 2] -= [x0, y0]
        premult = rgba.astype(np.float32)
        premult[:, :, :3] *= premult[:, :, 3:4] / 255.0
        warped = cv2.warpAffine(premult, M_roi, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
        alpha = warped[:, :, 3:4] / 255.0
        ys, xs = np.nonzero(alpha[:, :, 0] > 0.5)
        if len(xs):
            truth["box_px"] = [float(xs.min() + x0), float(ys.min() + y0), float(xs.max() + x0), float(ys.max() + y0)]
        return {"roi": (x0, y0, x1, y1), "color": warped[:, :, :3], "alpha": alpha, "truth": truth}

    def _paste_hand(self, img: np.ndarray) -> np.ndarray:
        if self._hand["roi"] is None:
            return img
        x0, y0, x1, y1 = self._hand["roi"]
        roi = img[y0:y1, x0:x1].astype(np.float32)
        img[y0:y1, x0:x1] = np.clip(roi * (1.0 - self._hand["alpha"]) + self._hand["color"] + 0.5,
                                    0, 255).astype(np.uint8)
        return img

    # ------------------------------------------------------------------ photometry
    def _gain_field(self) -> np.ndarray:
        # Over the whole sensor (lens vignetting, the room's light): a windowed mode gets the
        # part of the field its window covers, so its image is the crop of the full frame's.
        L = self.scene.lighting
        win = self.scene.camera.window
        W, H = win.sensor_width, win.sensor_height
        u = np.arange(self.model.width, dtype=np.float32) + np.float32(win.x_offset)
        v = np.arange(self.model.height, dtype=np.float32) + np.float32(win.y_offset)
        xn = (u - (W - 1) / 2.0) / ((W - 1) / 2.0)
        yn = (v - (H - 1) / 2.0) / ((H - 1) / 2.0)
        X, Y = np.meshgrid(xn, yn)
        g = L.gain * (1.0 + L.gradient[0] * X + L.gradient[1] * Y) * (1.0 - L.vignetting * (X ** 2 + Y ** 2) / 2.0)
        if L.spot is not None:
            su, sv, radius, strength = L.spot
            du = u[None, :] - su * W
            dv = v[:, None] - sv * H
            g = g * (1.0 + strength * np.exp(-(du ** 2 + dv ** 2) / (2.0 * (radius * W) ** 2)))
        g = np.maximum(g, 0.0).astype(np.float32)
        return cv2.merge([g, g, g])

    # ------------------------------------------------------------------ depth
    def depth_map(self, T_base_camera=None, object_poses: Optional[Mapping[str, np.ndarray]] = None,
                  gripper_poses: Optional[Mapping[str, np.ndarray]] = None) -> np.ndarray:
        """(H, W) float32 depth [m] (Z in the camera frame) of the surface each raw pixel sees:
        the table plane, the bars' top faces over their silhouettes (their sides approximated
        by the top face's plane), the gripper markers' plates (their printed square with the
        quiet zone, at the ``gripper_poses`` of :meth:`render`), :data:`_FAR_M` where no
        surface is seen. Table and bar markers lie on the table or a bar top, so they share its
        depth; the hand (a pasted cut-out) has none."""
        T = (self.scene.camera.T_base_camera if T_base_camera is None
             else check_transform(T_base_camera, "T_base_camera"))
        poses = self._object_poses(object_poses)
        grippers = self._gripper_poses(gripper_poses)
        key = self._geometry_key(T, poses, grippers)
        if self._depth_key != key:
            self._depth = self._compute_depth(invert_transform(T), poses, grippers)
            self._depth_key = key
        return self._depth

    def _compute_depth(self, T_cam_base: np.ndarray, poses: Dict[str, np.ndarray],
                       grippers: Optional[Dict[str, np.ndarray]] = None) -> np.ndarray:
        table = self.scene.table
        T_base_table = np.eye(4)
        T_base_table[:3, 3] = [table.center[0], table.center[1], table.z]
        depth = plane_depth(self.model, self._ideal_map, T_cam_base @ T_base_table)
        order = sorted(self.scene.objects, key=lambda o: -np.linalg.norm((T_cam_base @ poses[o.name])[:3, 3]))
        for obj in order:
            T_cam_obj = compose(T_cam_base, poses[obj.name])
            hl, hw = obj.length / 2.0, obj.width / 2.0
            xy = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
            local = np.vstack([np.column_stack([xy, np.zeros(4)]), np.column_stack([xy, -obj.height * np.ones(4)])])
            pts = self._raw_polygon(local @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3])
            if pts is None:
                continue
            self._paint_plane_depth(depth, pts, T_cam_obj)
        for m in self._placed_gripper_markers(grippers or {}):
            T_cam_marker = compose(T_cam_base, m.T_base_marker)
            h = m.outer_size / 2.0
            square = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
            pts = self._raw_polygon(square @ T_cam_marker[:3, :3].T + T_cam_marker[:3, 3])
            if pts is not None and _faces_camera(T_cam_marker):
                self._paint_plane_depth(depth, pts, T_cam_marker)
        depth.setflags(write=False)
        return depth

    def _paint_plane_depth(self, depth: np.ndarray, pts: np.ndarray, T_cam_plane: np.ndarray) -> None:
        """Overwrite ``depth`` inside the raw polygon ``pts`` with the depth of the plane z = 0 of
        ``T_cam_plane``."""
        H, W = depth.shape
        x0, y0 = np.maximum(np.floor(pts.min(axis=0)).astype(int) - 1, 0)
        x1, y1 = np.minimum(np.ceil(pts.max(axis=0)).astype(int) + 2, [W, H])
        if x1 <= x0 or y1 <= y0:
            return
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillPoly(mask, np.round((pts - [x0, y0]) * (1 << _POLY_SHIFT)).astype(np.int32).reshape(1, -1, 2), 1,
                     shift=_POLY_SHIFT)
        top = plane_depth(self.model, self._ideal_map[y0:y1, x0:x1], T_cam_plane)
        roi = depth[y0:y1, x0:x1]
        roi[mask > 0] = top[mask > 0]

    # ------------------------------------------------------------------ exposure
    def exposure_state(self, seed: Optional[int] = None) -> "ExposureState":
        """A fresh exposure state for :meth:`render` (the auto-exposure controller's gain, 1 at
        the start, and its seeded metering noise)."""
        return ExposureState.start(self.scene.seed if seed is None else int(seed))


@dataclass
class ExposureState:
    """The exposure gain of a camera whose auto-exposure is on (``camera.exposure: auto``),
    carried from frame to frame: :meth:`SceneRenderer.render` exposes a frame with ``gain``
    and then moves it (:class:`~dualgrasp.sim.scene.AutoExposure`). ``rng`` draws the
    controller's metering noise (seeded: the same seed gives the same gain sequence)."""

    gain: float
    rng: np.random.Generator = field(repr=False)

    @classmethod
    def start(cls, seed: int, gain: float = 1.0) -> "ExposureState":
        return cls(gain=float(gain), rng=np.random.default_rng((int(seed), 0x6165)))

    def update(self, frame_mean: float, controller) -> None:
        """Move the gain after a frame of mean grey ``frame_mean`` [DN] (controller:
        scene.AutoExposure)."""
        error = controller.target_mean / max(float(frame_mean), 1.0)
        gain = self.gain * error ** controller.rate * math.exp(controller.jitter * float(self.rng.standard_normal()))
        self.gain = float(np.clip(gain, controller.min_gain, controller.max_gain))


def _faces_camera(T_cam_marker: np.ndarray) -> bool:
    """Whether the printed face (z out of it) of a marker at ``T_cam_marker`` faces the camera
    (the camera centre lies on its +z side)."""
    return float(T_cam_marker[:3, 2] @ T_cam_marker[:3, 3]) < 0.0


def plane_depth(model: CameraModel, ideal_map: np.ndarray, T_cam_plane: np.ndarray) -> np.ndarray:
    """(h, w) float32 depth Z [m] where the rays of the pixels of ``ideal_map`` (their ideal,
    undistorted positions for ``model``'s K) meet the plane z = 0 of ``T_cam_plane``;
    :data:`_FAR_M` where a ray misses it (parallel or behind the camera)."""
    n = T_cam_plane[:3, 2]
    d = float(n @ T_cam_plane[:3, 3])
    K = model.K
    # n . (x, y, 1) for ideal pixels (u, v): x = (u - cx) / fx, y = (v - cy) / fy
    a, b = n[0] / K[0, 0], n[1] / K[1, 1]
    c = n[2] - a * K[0, 2] - b * K[1, 2]
    denom = a * ideal_map[..., 0] + b * ideal_map[..., 1] + c
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(np.abs(denom) > 1e-9, d / denom, -1.0)
    return np.where((z > 0) & (z < _FAR_M), z, _FAR_M).astype(np.float32)


def image_motion(model: CameraModel, ideal_map: np.ndarray, depth: np.ndarray, twist) -> np.ndarray:
    """(H, W, 2) float32 image velocity [px/s] of a static scene seen by a camera moving with
    ``twist`` = (vx, vy, vz, wx, wy, wz) [m/s, rad/s] in its optical frame: the interaction
    matrix of a point at depth Z and normalised position (x, y) (ideal image; the distortion's
    Jacobian is taken as 1)."""
    vx, vy, vz, wx, wy, wz = (float(v) for v in check_finite_array(twist, "camera_twist", shape=(6,)))
    K = model.K
    x = (ideal_map[..., 0] - K[0, 2]) / K[0, 0]
    y = (ideal_map[..., 1] - K[1, 2]) / K[1, 1]
    inv_z = 1.0 / np.maximum(depth, 1e-3)
    xdot = (-vx + x * vz) * inv_z + x * y * wx - (1.0 + x * x) * wy + y * wz
    ydot = (-vy + y * vz) * inv_z + (1.0 + y * y) * wx - x * y * wy - x * wz
    return np.stack([K[0, 0] * xdot, K[1, 1] * ydot], axis=-1).astype(np.float32)


class ImageFormer:
    """What the camera does to the rendered radiance: optical blur (with defocus by depth),
    motion blur, lighting x exposure, the sensor (shot + read noise, clip, tone curve),
    additive noise, JPEG. See :class:`~dualgrasp.sim.scene.ImageFormation` for the keys.

    Args:
        formation: the scene camera's ImageFormation.
        blur_sigma: optical blur of the lens in focus [px]; noise_sigma: additive Gaussian
            noise after the tone curve [DN].
        model: the camera model of the delivered image (K for defocus and motion).
        ideal_map: (H, W, 2) ideal position of every raw pixel (:func:`ideal_pixel_map`).
        gain_field: (H, W, C) float32 lighting gain; offset: lighting offset [DN] (flare).
    """

    def __init__(self, formation: ImageFormation, blur_sigma: float, noise_sigma: float, model: CameraModel,
                 ideal_map: np.ndarray, gain_field: np.ndarray, offset: float = 0.0):
        self.formation = formation
        self.blur_sigma = float(blur_sigma)
        self.noise_sigma = float(noise_sigma)
        self.model = model
        self.ideal_map = ideal_map
        self.gain_field = gain_field
        self.offset = float(offset)
        self._noise = None       # (seed, tile of N(0, noise_sigma) + offset): the plain path
        self._unit = None        # (seed, tile of N(0, 1)): the sensor path

    @property
    def needs_depth(self) -> bool:
        """Whether :meth:`blur` needs a depth map (defocus on)."""
        f = self.formation
        return f.focus_distance is not None and f.aperture > 0

    # ------------------------------------------------------------------ optics
    def defocus_sigma(self, depth: np.ndarray) -> np.ndarray:
        """Gaussian sigma [px] of the lens at each depth [m]: blur_sigma and the defocus disc
        (diameter fx * aperture * |1/z - 1/focus_distance|, sigma a quarter of it) in quadrature."""
        f = self.formation
        disc = self.model.fx * f.aperture * np.abs(1.0 / np.maximum(depth, 1e-3) - 1.0 / f.focus_distance)
        return np.sqrt(self.blur_sigma ** 2 + (0.25 * disc) ** 2).astype(np.float32)

    def blur(self, img: np.ndarray, depth: Optional[np.ndarray] = None) -> np.ndarray:
        """The lens: Gaussian ``blur_sigma`` (uint8 in, uint8 out, as before defocus existed),
        or with defocus (depth given) a blur whose sigma follows each pixel's depth: blurred
        copies at sigma levels (_DEFOCUS_STEP_PX apart) blended linearly per pixel (float32)."""
        if depth is None or not self.needs_depth:
            return cv2.GaussianBlur(img, (0, 0), self.blur_sigma) if self.blur_sigma > 0 else img
        sigma = self.defocus_sigma(depth)
        lo, hi = float(sigma.min()), float(sigma.max())
        step = max(_DEFOCUS_STEP_PX, (hi - lo) / (_DEFOCUS_LEVELS - 1))
        levels = lo + step * np.arange(max(1, int(np.ceil((hi - lo) / step - 1e-9)) + 1))
        src = img.astype(np.float32)
        copies = [cv2.GaussianBlur(src, (0, 0), float(s)) if s > 1e-3 else src for s in levels]
        if len(copies) == 1:
            return copies[0]
        position = np.clip((sigma - lo) / step, 0.0, len(levels) - 1.0)
        k = np.minimum(position.astype(np.int32), len(levels) - 2)
        w = (position - k)[..., None] if img.ndim == 3 else position - k
        out = np.empty_like(src)
        for i in range(len(levels) - 1):
            sel = k == i
            if np.any(sel):
                wi = w[sel]
                out[sel] = copies[i][sel] * (1.0 - wi) + copies[i + 1][sel] * wi
        return out

    def motion_blur(self, img: np.ndarray, depth: np.ndarray, twist) -> np.ndarray:
        """Each pixel averaged along the image motion of the scene over ``exposure_time``
        (:func:`image_motion`): samples at the midpoints of the motion's steps, one remap each
        (float32 out; the image unchanged when nothing moves by a hundredth of a pixel)."""
        motion = image_motion(self.model, self.ideal_map, depth, twist) * np.float32(self.formation.exposure_time)
        length = float(np.max(np.abs(motion))) if motion.size else 0.0
        if length < 1e-2:
            return img
        samples = int(np.clip(np.ceil(2.0 * length), 2, _MOTION_SAMPLES_MAX))
        H, W = img.shape[:2]
        gx, gy = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
        src = img.astype(np.float32)
        out = np.zeros_like(src)
        for k in range(samples):
            s = np.float32((k + 0.5) / samples - 0.5)
            out += cv2.remap(src, gx + s * motion[..., 0], gy + s * motion[..., 1], cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
        out *= np.float32(1.0 / samples)
        return out

    # ------------------------------------------------------------------ sensor
    def _window(self, tile: np.ndarray, rng: np.random.Generator, shape) -> np.ndarray:
        dy, dx = (int(v) for v in rng.integers(0, _NOISE_PAD, size=2))
        return tile[dy:dy + shape[0], dx:dx + shape[1]]

    def _noise_tile(self, seed: int, shape) -> np.ndarray:
        """A float32 tile of N(0, noise_sigma) noise plus the lighting offset, _NOISE_PAD px larger
        than the image each way, drawn once per seed; each frame adds a window of it at a
        pseudo-random offset (see :meth:`expose`): a slice instead of 3 M normal deviates."""
        if self._noise is None or self._noise[0] != seed:
            H, W = shape[:2]
            rng = np.random.default_rng((int(seed), 0x6E6F697365))
            tile = rng.standard_normal((H + _NOISE_PAD, W + _NOISE_PAD) + tuple(shape[2:]), dtype=np.float32)
            tile *= np.float32(self.noise_sigma)
            tile += np.float32(self.offset)
            self._noise = (seed, tile)
        return self._noise[1]

    def _unit_tile(self, seed: int, shape) -> np.ndarray:
        """A float32 tile of N(0, 1), windowed per frame like :meth:`_noise_tile` (the sensor's
        noise, scaled per pixel)."""
        if self._unit is None or self._unit[0] != seed:
            H, W = shape[:2]
            rng = np.random.default_rng((int(seed), 0x73656E736F72))
            self._unit = (seed, rng.standard_normal((H + _NOISE_PAD, W + _NOISE_PAD) + tuple(shape[2:]),
                                                    dtype=np.float32))
        return self._unit[1]

    def expose(self, img: np.ndarray, frame_index: int, seed: int, gain: float = 1.0) -> np.ndarray:
        """Lighting, exposure and the sensor; uint8 out.

        Plain (no sensor model): ``gain * gain_field * img + offset + noise``, rounded and
        saturated to 0..255 (exactly the renderer's photometry before the sensor model, for
        gain 1). Sensor model (``shot_noise``, ``read_noise`` or ``gamma`` set): the linear
        signal ``S = gain * (gain_field * img + offset)`` gets shot and read noise
        (variance read_noise^2 + shot_noise * S, per channel), is clipped to 0..255 (the
        sensor's white), goes through the tone curve 255 (S / 255)^(1/gamma), and gets
        ``noise_sigma``. The noise of frame ``k`` is a window of a seeded tile at an offset
        drawn from ``default_rng((seed, k))``: the image is a pure function of (seed, k).
        """
        f = self.formation
        field_ = self.gain_field if gain == 1.0 else self.gain_field * np.float32(gain)
        out = cv2.multiply(img, field_, dtype=cv2.CV_32F)
        rng = np.random.default_rng((int(seed), int(frame_index)))
        shape = out.shape
        if not f.sensor_model:
            if self.noise_sigma > 0:
                cv2.add(out, self._window(self._noise_tile(seed, shape), rng, shape), dst=out)
            elif self.offset != 0:
                cv2.add(out, (self.offset,) * 3 + (0.0,), dst=out)
            cv2.max(out, 0.0, dst=out)           # convertScaleAbs takes |x|: clamp negatives first
            return cv2.convertScaleAbs(out)      # rounds to nearest and saturates at 255
        if self.offset != 0:
            out += np.float32(gain * self.offset)
        if f.read_noise > 0 or f.shot_noise > 0:
            variance = np.float32(f.shot_noise) * np.maximum(out, 0.0) + np.float32(f.read_noise ** 2)
            out += np.sqrt(variance) * self._window(self._unit_tile(seed, shape), rng, shape)
        np.clip(out, 0.0, 255.0, out=out)
        if f.gamma != 1.0:
            out = np.float32(255.0) * np.power(out * np.float32(1.0 / 255.0), np.float32(1.0 / f.gamma))
        if self.noise_sigma > 0:
            out += np.float32(self.noise_sigma) * self._window(self._unit_tile(seed, shape), rng, shape)
        cv2.max(out, 0.0, dst=out)
        return cv2.convertScaleAbs(out)

    def compress(self, img: np.ndarray) -> np.ndarray:
        """The frame through JPEG at ``jpeg_quality`` (cv2.imencode / imdecode), or unchanged."""
        q = self.formation.jpeg_quality
        if q is None:
            return img
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(q)])
        if not ok:
            raise RuntimeError("cv2.imencode could not compress the frame to JPEG")
        return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
