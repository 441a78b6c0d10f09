"""A simulated, calibrated stereo rig in front of the Kamal-ol-molk frame.

Two 1280×720 cameras with radial/tangential lens distortion stand side by side in
front of the vertical cable plane (task frame: x right, y up, z out of the plane
towards the cameras, origin at the bottom-left anchor) and look at the centre of the
2.16 m × 1.8 m frame. :meth:`SimStereoRig.render` draws the bright end-effector
marker (a disc in the plane z = 0) at a given task position; :meth:`render_board_views`
draws calibration boards at random poses seen by both cameras.

What it models: pinhole + OpenCV 5-coefficient distortion, exact disc coverage by
dense area sampling (so the centroid truth is the projected disc centre), sensor
Gaussian noise, optical Gaussian blur, dropped frames. What it does not model:
rolling shutter, motion blur, vignetting, exposure saturation dynamics, occlusion
by the cables.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from vision.boards import BoardSpec
from vision.calibration import StereoCalibration

#: Frame of the Kamal-ol-molk robot, m (c × d).
FRAME_WIDTH_M = 2.16
FRAME_HEIGHT_M = 1.8


def look_at(center: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation world→camera (OpenCV axes: x right, y down, z forward) of a camera at
    ``center`` looking at ``target`` with ``up`` the world's upward direction."""
    z = np.asarray(target, float) - np.asarray(center, float)
    z /= np.linalg.norm(z)
    x = np.cross(-np.asarray(up, float), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


@dataclass(frozen=True)
class CameraTruth:
    """One camera's true model.

    Attributes:
        K: 3×3 intrinsic matrix, px.
        D: distortion (k1, k2, p1, p2, k3).
        R_cam_task: rotation task→camera; ``p_cam = R_cam_task @ (p_task - center_task)``.
        center_task: optical centre in the task frame, m.
    """

    K: np.ndarray
    D: np.ndarray
    R_cam_task: np.ndarray
    center_task: np.ndarray

    @property
    def rvec_tvec(self) -> tuple[np.ndarray, np.ndarray]:
        """Rodrigues vector and translation of the task→camera transform."""
        rvec, _ = cv2.Rodrigues(self.R_cam_task)
        return rvec.reshape(3), -self.R_cam_task @ self.center_task

    def project(self, p_task: np.ndarray) -> np.ndarray:
        """Distorted pixel coordinates of task points, shape (N, 2).

        The OpenCV model written out in numpy: ``cv2.projectPoints`` costs ~1 ms for
        the few thousand disc samples of one marker, this ~0.1 ms.
        """
        pts = np.asarray(p_task, float).reshape(-1, 3)
        pc = (pts - self.center_task) @ self.R_cam_task.T
        x = pc[:, 0] / pc[:, 2]
        y = pc[:, 1] / pc[:, 2]
        k1, k2, p1, p2, k3 = self.D
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        K = self.K
        return np.column_stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]])


@dataclass(frozen=True)
class RigTruth:
    """The rig's true calibration in the conventions of :mod:`vision.calibration`.

    Attributes:
        K1, D1, K2, D2: left / right intrinsics and distortion.
        R, T: right camera pose w.r.t. the left (``p_right = R p_left + T``), T in m.
        R_task_cam, t_task_cam: registration left camera → task
            (``p_task = R_task_cam p_left + t_task_cam``), m.
        image_size: (width, height), px.
    """

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    R_task_cam: np.ndarray
    t_task_cam: np.ndarray
    image_size: tuple[int, int]

    @property
    def baseline_m(self) -> float:
        """Distance between the optical centres, m."""
        return float(np.linalg.norm(self.T))

    def calibration(self) -> StereoCalibration:
        """These true parameters as a registered calibration (reprojection RMS 0 px)."""
        return StereoCalibration(
            K1=self.K1,
            D1=self.D1,
            K2=self.K2,
            D2=self.D2,
            R=self.R,
            T=self.T,
            image_size=self.image_size,
            rms_px=0.0,
            R_task_cam=self.R_task_cam,
            t_task_cam=self.t_task_cam,
        )


@dataclass
class _RayCache:
    """Undistorted normalised rays of every 2×2 sub-pixel sample of one camera."""

    rays: np.ndarray  # (2H, 2W, 2) float32 normalised (x, y) per sub-sample


@dataclass
class SimStereoRig:
    """A synthetic lab stereo rig facing the Kamal-ol-molk frame.

    Args:
        image_size: (width, height), px.
        baseline_m: distance between the two cameras, m (0.05–2.0).
        distance_m: distance from the cable plane to the cameras, m (0.5–10).
        focal_px: nominal focal length of the left camera, px (the right differs by 0.6 %).
        marker_diameter_m: diameter of the bright marker disc, m (0.002–0.2).
        noise_sigma_dn: sensor noise, grey levels (0–50).
        blur_sigma_px: optical blur, px (0 = none; up to 5).
        drop_prob: probability that a stereo pair is lost (render returns None), [0, 1).
        background_dn, marker_dn: grey levels of background and marker.
        seed: random seed; every frame's noise is a function of (seed, frame index).
    """

    image_size: tuple[int, int] = (1280, 720)
    baseline_m: float = 0.4
    distance_m: float = 2.3
    focal_px: float = 820.0
    marker_diameter_m: float = 0.02
    noise_sigma_dn: float = 2.0
    blur_sigma_px: float = 0.0
    drop_prob: float = 0.0
    background_dn: float = 16.0
    marker_dn: float = 230.0
    seed: int = 0
    cameras: tuple[CameraTruth, CameraTruth] = field(init=False)
    truth: RigTruth = field(init=False)

    _DISC_SAMPLES = 4096
    _NOISE_BANK = 6

    def __post_init__(self) -> None:
        w, h = self.image_size
        if not (64 <= w <= 8192 and 64 <= h <= 8192):
            raise ValueError(f"image_size={self.image_size}: allowed 64..8192 px each")
        _check("baseline_m", self.baseline_m, 0.05, 2.0)
        _check("distance_m", self.distance_m, 0.5, 10.0)
        _check("focal_px", self.focal_px, 50.0, 20000.0)
        _check("marker_diameter_m", self.marker_diameter_m, 0.002, 0.2)
        _check("noise_sigma_dn", self.noise_sigma_dn, 0.0, 50.0)
        _check("blur_sigma_px", self.blur_sigma_px, 0.0, 5.0)
        if not 0.0 <= self.drop_prob < 1.0:
            raise ValueError(f"drop_prob={self.drop_prob}: allowed [0, 1)")
        target = np.array([FRAME_WIDTH_M / 2, FRAME_HEIGHT_M / 2, 0.0])
        up = np.array([0.0, 1.0, 0.0])
        f = self.focal_px
        cams = []
        for sign, df, dc, dist in (
            (-1.0, 1.0, (3.2, -4.1), (-0.12, 0.06, 0.0005, -0.0003, 0.0)),
            (+1.0, 1.006, (-5.3, 2.7), (-0.11, 0.05, -0.0004, 0.0002, 0.0)),
        ):
            center = target + np.array([sign * self.baseline_m / 2, 0.02, self.distance_m])
            K = np.array([[f * df, 0.0, w / 2 + dc[0]], [0.0, f * df, h / 2 + dc[1]], [0, 0, 1]])
            cams.append(CameraTruth(K, np.array(dist), look_at(center, target, up), center))
        self.cameras = (cams[0], cams[1])
        left, right = cams
        R = right.R_cam_task @ left.R_cam_task.T
        T = right.R_cam_task @ (left.center_task - right.center_task)
        self.truth = RigTruth(
            K1=left.K.copy(),
            D1=left.D.copy(),
            K2=right.K.copy(),
            D2=right.D.copy(),
            R=R,
            T=T,
            R_task_cam=left.R_cam_task.T.copy(),
            t_task_cam=left.center_task.copy(),
            image_size=(w, h),
        )
        # Sunflower sampling of the unit disc: uniform density, isotropic.
        n = self._DISC_SAMPLES
        k = np.arange(n) + 0.5
        rad = np.sqrt(k / n)
        ang = k * np.pi * (3.0 - np.sqrt(5.0))
        self._disc = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
        rng = np.random.default_rng([self.seed, 0xBA5E])
        self._bank = [
            [self._noisy_background(rng) for _ in range(self._NOISE_BANK)] for _ in range(2)
        ]
        self._rays: list[_RayCache | None] = [None, None]
        self._frame = 0

    # marker rendering -----------------------------------------------------------
    def _noisy_background(self, rng: np.random.Generator) -> np.ndarray:
        w, h = self.image_size
        img = rng.normal(self.background_dn, self.noise_sigma_dn, (h, w))
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def marker_pixels(self, p_task: np.ndarray | Sequence[float]) -> np.ndarray:
        """True pixel position of the marker centre in (left, right), shape (2, 2)."""
        p = _as_task3(p_task)
        return np.stack([cam.project(p)[0] for cam in self.cameras])

    def render(
        self, p_task: np.ndarray | Sequence[float], frame: int | None = None
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Left and right uint8 images of the marker at task position ``p_task``.

        Args:
            p_task: marker centre, m: (x, y) in the cable plane or (x, y, z).
            frame: frame index that seeds this frame's noise and drop (default: a
                counter incremented on every call). The same (seed, frame, p_task)
                always gives the same images.
        Returns:
            (left, right), each (height, width) uint8, or None when the pair is dropped.
        """
        if frame is None:
            frame = self._frame
            self._frame += 1
        p = _as_task3(p_task)
        rng = np.random.default_rng([self.seed, int(frame)])
        if self.drop_prob > 0.0 and rng.random() < self.drop_prob:
            return None
        r = self.marker_diameter_m / 2
        disc = np.column_stack(
            [
                p[0] + r * self._disc[:, 0],
                p[1] + r * self._disc[:, 1],
                np.full(len(self._disc), p[2]),
            ]
        )
        out = []
        for i, cam in enumerate(self.cameras):
            img = self._bank[i][int(frame) % self._NOISE_BANK].copy()
            self._draw_disc(img, cam, p, disc, r, rng)
            out.append(img)
        return out[0], out[1]

    def _draw_disc(
        self,
        img: np.ndarray,
        cam: CameraTruth,
        center: np.ndarray,
        disc: np.ndarray,
        r: float,
        rng: np.random.Generator,
    ) -> None:
        h, w = img.shape
        uv = cam.project(disc)
        # Local metres→pixels scale gives the projected area, hence how many of the
        # uniform samples a fully covered pixel receives.
        c, ex, ey = cam.project(np.array([center, center + [r, 0, 0], center + [0, r, 0]]))
        area_px = np.pi * abs(np.linalg.det(np.column_stack([ex - c, ey - c])))
        per_px = len(disc) / max(area_px, 1e-9)
        pad = 2 + int(np.ceil(3 * self.blur_sigma_px))
        u0 = int(np.floor(uv[:, 0].min() + 0.5)) - pad
        v0 = int(np.floor(uv[:, 1].min() + 0.5)) - pad
        u1 = int(np.floor(uv[:, 0].max() + 0.5)) + pad + 1
        v1 = int(np.floor(uv[:, 1].max() + 0.5)) + pad + 1
        if u1 <= 0 or v1 <= 0 or u0 >= w or v0 >= h:
            return
        pw, ph = u1 - u0, v1 - v0
        iu = np.floor(uv[:, 0] + 0.5).astype(np.int64) - u0
        iv = np.floor(uv[:, 1] + 0.5).astype(np.int64) - v0
        cover = np.bincount(iv * pw + iu, minlength=pw * ph).reshape(ph, pw) / per_px
        signal = np.minimum(cover, 1.0) * (self.marker_dn - self.background_dn)
        if self.blur_sigma_px > 0:
            # OpenCV's stubs type the result as any numeric array; the input is float64
            signal = np.asarray(cv2.GaussianBlur(signal, (0, 0), self.blur_sigma_px), dtype=np.float64)
        patch = self.background_dn + signal
        if self.noise_sigma_dn > 0:
            patch = patch + rng.normal(0.0, self.noise_sigma_dn, patch.shape)
        patch = np.clip(np.rint(patch), 0, 255).astype(np.uint8)
        # clip the patch to the image
        a0, b0 = max(u0, 0), max(v0, 0)
        a1, b1 = min(u1, w), min(v1, h)
        img[b0:b1, a0:a1] = patch[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0]

    # calibration boards ---------------------------------------------------------
    def _ray_cache(self, i: int) -> _RayCache:
        cache = self._rays[i]
        if cache is None:
            w, h = self.image_size
            cam = self.cameras[i]
            # 2×2 sub-samples of each pixel at ±0.25 px about its centre
            us = (np.arange(2 * w) - 0.5) / 2.0
            vs = (np.arange(2 * h) - 0.5) / 2.0
            grid = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 1, 2)
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)
            rays = cv2.undistortPoints(grid, cam.K, cam.D, None, None, criteria=crit)
            cache = _RayCache(rays.reshape(2 * h, 2 * w, 2).astype(np.float32))
            self._rays[i] = cache
        return cache

    def render_board(
        self,
        spec: BoardSpec,
        R_task_board: np.ndarray,
        t_task_board: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Left/right images of ``spec`` at the given board→task pose.

        Args:
            spec: the board.
            R_task_board, t_task_board: ``p_task = R_task_board p_board + t_task_board``, m.
            rng: noise source (default: seeded from the rig seed).
        """
        rng = rng or np.random.default_rng([self.seed, 0xB0A2D])
        ppm = 3000.0
        tex = spec.texture(ppm)
        tex = cv2.GaussianBlur(tex, (0, 0), 1.0)
        white, black, paper = 200.0, 30.0, 90.0
        tex_f: np.ndarray = (black + (white - black) * (tex.astype(np.float32) / 255.0)).astype(np.float32)
        # a white border around the pattern, as a printed sheet has
        margin = int(round(0.4 * spec.square_m * ppm))
        tex_f = cv2.copyMakeBorder(
            tex_f, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=white
        )
        out = []
        for i, cam in enumerate(self.cameras):
            rays = self._ray_cache(i).rays
            R_cb = cam.R_cam_task @ R_task_board
            t_cb = cam.R_cam_task @ (t_task_board - cam.center_task)
            # A plane maps to normalised image coordinates by a homography; its inverse,
            # scaled to texture pixels, gives the texture sample of every ray.
            M = np.column_stack([R_cb[:, 0], R_cb[:, 1], t_cb])
            A = np.array([[ppm, 0.0, margin - 0.5], [0.0, ppm, margin - 0.5], [0, 0, 1]])
            tex_xy = cv2.perspectiveTransform(rays.reshape(-1, 1, 2), A @ np.linalg.inv(M))
            tex_xy = tex_xy.reshape(rays.shape)
            big = cv2.remap(
                tex_f,
                tex_xy[..., 0],
                tex_xy[..., 1],
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=paper,
            )
            w, h = self.image_size
            img = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
            img = cv2.GaussianBlur(img, (0, 0), 0.6)
            if self.noise_sigma_dn > 0:
                img = img + rng.normal(0.0, self.noise_sigma_dn, img.shape)
            out.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
        return out[0], out[1]

    def board_pose_in_plane(
        self, spec: BoardSpec, origin_xy_m: tuple[float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pose of a board laid flat in the cable plane, printed side to the cameras,
        its top-left outer pattern corner at task (x, y) = ``origin_xy_m``; board x
        along task x, board y along task −y."""
        R = np.diag([1.0, -1.0, -1.0])
        return R, np.array([origin_xy_m[0], origin_xy_m[1], 0.0])

    def random_board_pose(
        self,
        spec: BoardSpec,
        rng: np.random.Generator,
        max_tilt_deg: float = 35.0,
        tries: int = 200,
    ) -> tuple[np.ndarray, np.ndarray]:
        """A board pose in front of the rig that both cameras see whole (with margin)."""
        w_m, h_m = spec.size_m
        w, h = self.image_size
        corners = np.array([[0, 0, 0], [w_m, 0, 0], [w_m, h_m, 0], [0, h_m, 0]], float)
        base = np.diag([1.0, -1.0, -1.0])
        for _ in range(tries):
            tilt = np.deg2rad(rng.uniform(-max_tilt_deg, max_tilt_deg, 2))
            roll = np.deg2rad(rng.uniform(-12, 12))
            Rx, _ = cv2.Rodrigues(np.array([tilt[0], 0.0, 0.0]))
            Ry, _ = cv2.Rodrigues(np.array([0.0, tilt[1], 0.0]))
            Rz, _ = cv2.Rodrigues(np.array([0.0, 0.0, roll]))
            R = Rx @ Ry @ Rz @ base
            depth = rng.uniform(0.45, 0.6) * self.distance_m
            ctr_xy = np.array([FRAME_WIDTH_M / 2, FRAME_HEIGHT_M / 2])
            spread = np.array([0.45, 0.3]) * (self.distance_m - depth)
            ctr = np.array([*(ctr_xy + rng.uniform(-1, 1, 2) * spread), self.distance_m - depth])
            t = ctr - R @ np.array([w_m / 2, h_m / 2, 0.0])
            pts = corners @ R.T + t
            ok = True
            for cam in self.cameras:
                uv = cam.project(pts)
                if not (
                    np.all(uv[:, 0] > 20)
                    and np.all(uv[:, 0] < w - 20)
                    and np.all(uv[:, 1] > 20)
                    and np.all(uv[:, 1] < h - 20)
                ):
                    ok = False
                    break
            if ok:
                return R, t
        raise ValueError(
            f"no board pose within {tries} tries: board {w_m:.2f}×{h_m:.2f} m too large "
            f"for the rig's field of view"
        )

    def render_board_views(
        self, board_spec: BoardSpec | None = None, count: int = 16, seed: int = 0
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """``count`` stereo views of a board at random poses both cameras see.

        Args:
            board_spec: the board (default: the default ChArUco board).
            count: number of views, 1–500.
            seed: pose and noise seed.
        """
        spec = board_spec or BoardSpec()
        if not 1 <= count <= 500:
            raise ValueError(f"count={count}: allowed 1..500")
        rng = np.random.default_rng([self.seed, seed, 0x5EED])
        views = []
        for _ in range(count):
            R, t = self.random_board_pose(spec, rng)
            views.append(self.render_board(spec, R, t, rng))
        return views


def _check(name: str, value: float, lo: float, hi: float) -> None:
    if not (np.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name}={value}: allowed [{lo}, {hi}]")


def _as_task3(p_task: np.ndarray | Sequence[float]) -> np.ndarray:
    p = np.asarray(p_task, dtype=float).reshape(-1)
    if p.size == 2:
        p = np.array([p[0], p[1], 0.0])
    if p.size != 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"p_task={p_task!r}: allowed a finite 2-vector (x, y) or 3-vector, m")
    return p
