"""Calibration boards: ChArUco (default) and chessboard, their detection with
subpixel refinement, and a printable texture (used by the simulated camera).

Board coordinates follow OpenCV: origin at the board's top-left outer corner,
x to the right, y down the printed sheet, z into the board, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: Subpixel refinement stop criteria shared by both detectors.
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)


def dictionary_names() -> list[str]:
    """Names of the predefined ArUco dictionaries this OpenCV offers (e.g. ``DICT_4X4_50``)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n[5].isdigit())


@dataclass(frozen=True, slots=True)
class BoardSpec:
    """A calibration board.

    Attributes:
        kind: ``"charuco"`` or ``"chessboard"``.
        cols, rows: ChArUco: squares across and down; chessboard: *inner corners*
            across and down (OpenCV's pattern size).
        square_m: side of one square, m.
        marker_m: ChArUco marker side, m (< square_m); ignored for chessboards.
        dictionary: ArUco dictionary name (ChArUco only), e.g. ``"DICT_4X4_50"``.
    """

    kind: str = "charuco"
    cols: int = 10
    rows: int = 7
    square_m: float = 0.07
    marker_m: float = 0.052
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        if self.kind not in ("charuco", "chessboard"):
            raise ValueError(f"board kind {self.kind!r}: allowed 'charuco' or 'chessboard'")
        low = 3 if self.kind == "charuco" else 2
        for name, val in (("cols", self.cols), ("rows", self.rows)):
            if not isinstance(val, int) or not low <= val <= 64:
                raise ValueError(f"board {name}={val!r}: allowed an integer in [{low}, 64]")
        if not 0.001 <= self.square_m <= 1.0:
            raise ValueError(f"board square_m={self.square_m}: allowed [0.001, 1.0] m")
        if self.kind == "charuco":
            if not 0.0 < self.marker_m < self.square_m:
                raise ValueError(
                    f"board marker_m={self.marker_m}: allowed (0, square_m={self.square_m}) m"
                )
            if self.dictionary not in dictionary_names():
                raise ValueError(
                    f"board dictionary {self.dictionary!r}: allowed one of "
                    f"{', '.join(dictionary_names())}"
                )
            needed = (self.cols * self.rows) // 2
            size = int(self.dictionary.split("_")[-1])
            if needed > size:
                raise ValueError(
                    f"board {self.cols}x{self.rows} needs {needed} markers; "
                    f"{self.dictionary} has only {size}"
                )

    # geometry ----------------------------------------------------------------------
    @property
    def squares(self) -> tuple[int, int]:
        """Squares across and down of the printed pattern."""
        if self.kind == "charuco":
            return self.cols, self.rows
        return self.cols + 1, self.rows + 1

    @property
    def size_m(self) -> tuple[float, float]:
        """Printed pattern width and height, m."""
        sx, sy = self.squares
        return sx * self.square_m, sy * self.square_m

    def corner_points(self) -> np.ndarray:
        """Board coordinates of every corner id, shape (N, 3), m (row-major, ids 0..N-1)."""
        nx, ny = self.squares[0] - 1, self.squares[1] - 1
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny))
        pts = np.stack([(ii.ravel() + 1.0), (jj.ravel() + 1.0), np.zeros(nx * ny)], axis=1)
        return pts * np.array([self.square_m, self.square_m, 1.0])

    @property
    def corner_count(self) -> int:
        """Number of corners (ids) on the board."""
        return (self.squares[0] - 1) * (self.squares[1] - 1)

    def cv_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV ChArUco board (ChArUco only)."""
        if self.kind != "charuco":
            raise ValueError("cv_board() is for ChArUco boards only")
        dic = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            (self.cols, self.rows), float(self.square_m), float(self.marker_m), dic
        )

    def texture(self, px_per_m: float) -> np.ndarray:
        """The printed pattern as a uint8 image (255 white, 0 black), no margin.

        Pixel (i, j) covers board coordinates [i, i+1) / px_per_m across, [j, j+1) down.
        """
        w_m, h_m = self.size_m
        w, h = int(round(w_m * px_per_m)), int(round(h_m * px_per_m))
        if self.kind == "charuco":
            return self.cv_board().generateImage((w, h), marginSize=0, borderBits=1)
        sx, sy = self.squares
        u = (np.arange(w) + 0.5) / px_per_m // self.square_m
        v = (np.arange(h) + 0.5) / px_per_m // self.square_m
        black = ((u[None, :] + v[:, None]) % 2) == 0
        return np.where(black, 0, 255).astype(np.uint8)


@dataclass(slots=True)
class BoardDetection:
    """Corners of one board found in one image.

    Attributes:
        ids: corner ids, shape (N,), ascending.
        image_points: pixel coordinates, shape (N, 2), float32.
        object_points: board coordinates, shape (N, 3), float32, m.
    """

    ids: np.ndarray
    image_points: np.ndarray
    object_points: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.size)


class BoardDetector:
    """Finds a board's corners in grayscale images, refined to subpixel accuracy."""

    def __init__(self, spec: BoardSpec) -> None:
        self.spec = spec
        self._corners = spec.corner_points().astype(np.float32)
        if spec.kind == "charuco":
            params = cv2.aruco.CharucoParameters()
            params.minMarkers = 2
            dparams = cv2.aruco.DetectorParameters()
            dparams.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
            self._charuco = cv2.aruco.CharucoDetector(spec.cv_board(), params, dparams)

    def detect(self, image: np.ndarray) -> BoardDetection | None:
        """Corners in ``image`` (uint8 grayscale), or None when the board is not found."""
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self.spec.kind == "charuco":
            return self._detect_charuco(image)
        return self._detect_chessboard(image)

    def _detect_charuco(self, image: np.ndarray) -> BoardDetection | None:
        corners, ids, _, _ = self._charuco.detectBoard(image)
        if ids is None or len(ids) < 4:
            return None
        # CharucoDetector already refines the interpolated corners with cornerSubPix;
        # a second pass was measured to pull them towards the markers (0.06 vs 0.05 px).
        ids = ids.reshape(-1).astype(np.int32)
        pts = corners.reshape(-1, 2).astype(np.float32)
        order = np.argsort(ids)
        ids, pts = ids[order], pts[order]
        return BoardDetection(ids, pts, self._corners[ids])

    def _detect_chessboard(self, image: np.ndarray) -> BoardDetection | None:
        size = (self.spec.cols, self.spec.rows)
        # The classic detector + cornerSubPix measured 0.04 px on rendered views in 6 ms;
        # the SB detector 0.07 px in 60–400 ms. SB stays as the fallback for hard views.
        found, pts = cv2.findChessboardCorners(
            image, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if not found:
            found, pts = cv2.findChessboardCornersSB(image, size, flags=0)
            if not found:
                return None
        pts = pts.reshape(-1, 2).astype(np.float32)
        # The pattern is symmetric under a half turn; label it so that corner 0 is the
        # one nearest the image's top-left, which keeps both cameras of a pair consistent.
        if pts[0].sum() > pts[-1].sum():
            pts = pts[::-1].copy()
        spacing = float(
            np.median(np.linalg.norm(np.diff(pts.reshape(self.spec.rows, -1, 2), axis=1), axis=2))
        )
        half = int(np.clip(round(spacing * 0.3), 2, 10))
        pts = cv2.cornerSubPix(
            image, pts.reshape(-1, 1, 2), (half, half), (-1, -1), _SUBPIX_CRITERIA
        )
        ids = np.arange(len(pts), dtype=np.int32)
        return BoardDetection(ids, pts.reshape(-1, 2), self._corners.copy())
