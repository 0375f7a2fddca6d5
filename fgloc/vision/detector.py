"""The fast multi-landmark detector: one grayscale frame -> every landmark in it.

Spec section 3 design (4 x 5 squares, 12 inner corners, ID row of 4 circles under the
columns).  The thesis (section 5.3) runs ``cv2.findChessboardCorners`` on the full-resolution
frame again and again, painting over each board found; the final, failing search is slow
(seconds to a minute on 2592 x 1944, see :mod:`fgloc.vision.thesis_detector`).  Here:

1. **Candidates, cheaply** (reduced image, at most ``candidate_max_width`` wide): adaptive
   threshold, dark blobs eroded apart, contours approximated to convex quads.  The ten black
   squares of a board touch diagonally at the twelve inner corners, so quads whose vertices
   coincide are linked; a board is a cluster of quads and its inner corners are the linked
   vertex pairs.  Clusters that are not a clean 10-quad / 12-corner board get a second
   chance from ``cv2.findChessboardCorners`` on their small region only.
2. **Ordering** for any in-plane rotation: the 4 extreme corners of the 12 points give 8
   corner-to-grid assignments; a homography per assignment must land on all 12 points (the
   3 x 4 grid is not square, so 90 degree turns fail), the printed face seen from the front
   fixes the handedness (no mirror images), and the checker colours — which flip under a
   180 degree turn of a 4 x 5 board — pick the side the ID row is on (corner 0 next to it).
3. **Full resolution**: ``cv2.cornerSubPix`` with a window scaled to the square size, a
   plane-homography check of the refined corners in undistorted pixels, PnP with the
   calibration's distortion (:mod:`fgloc.vision.pnp`), then the 4 ID bits read at the circle
   centres projected through that pose, with the rings and the paper between them checked too.

**Local contrast.**  A field has shadows and glare: one side of a board may get half the light
of the other, a glare spot may brighten the paper beside the ID row.  Wherever black is told
from white the comparison is local: the candidates come from an adaptive threshold, the
squares' colours are judged pair by pair (each white square against the black squares it
shares an edge with), and each ID circle's centre is compared with its own surroundings (the
paper around that circle, the circle's ring or the nearest black square), not with one
black/white midpoint for the whole board (the thesis's section 5.3 rule, kept selectable with
``local_contrast: false`` for comparison).  A bit that is not clearly on one side of its local
midpoint rejects the board ("ambiguous"): an id is read or refused, never guessed.

Boards that are partial (touching the image border, a square or the ID row out of view), too small, too low
in contrast or ambiguous (orientation, bits, geometry) are rejected and counted by reason;
an id that is not in landmarks.yaml is returned separately so the caller can log and count it.
cv2 and numpy only.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import cv2
import numpy as np

from fgloc import camera as camera_model
from fgloc.errors import ConfigError, VisionError
from fgloc.vision import artwork
from fgloc.vision.pnp import project_landmark, solve_pnp

#: Rejection reasons, in the order they are reported.
REJECT_REASONS = ("partial", "too_small", "low_contrast", "ambiguous")


@dataclass(frozen=True)
class DetectorConfig:
    """Detector settings (``configs/detector.yaml``, section ``detector``).

    candidate_max_width : reduced image width for the candidate search, pixels.
    threshold_block : adaptive threshold block as a fraction of the reduced width.
    threshold_offset : grey levels below the local mean that count as dark.
    min_quad_px : smallest black-square side on the reduced image, pixels.
    min_square_px : smallest board square side at full resolution, pixels ("too small").
    min_contrast : smallest white-minus-black grey level of a board ("too low contrast").
    max_homography_rms : largest RMS (pixels) of the refined corners about a plane homography
        in undistorted pixels ("ambiguous" geometry above it).
    subpix_window : cornerSubPix half-window as a fraction of the square side ...
    subpix_window_min, subpix_window_max : ... clipped to this range, pixels.
    border_margin : corners and ID circles must lie this far inside the image, pixels.
    bit_margin : an ID bit (and each ring / paper check) must differ from the black-white
        midpoint by at least this fraction of half the contrast ("ambiguous" otherwise).
    fallback_chessboard : give incomplete clusters a second try with findChessboardCorners.
    erode_px : side of the square erosion kernel that splits black squares touching at
        corners, pixels of the reduced image.
    max_quad_area : largest candidate quad area, fraction of the reduced image area.
    quad_approx_eps : polygon-approximation tolerances tried in turn (first giving 4
        vertices wins), fractions of the contour perimeter.
    quad_area_ratio : (min, max) of the quad's area over its contour's area (shape check).
    quad_max_side_ratio : longest over shortest quad side, at most (shape check).
    link_tolerance : quad vertices of a board link within this fraction of the smaller
        quad's side ...
    link_gap_px : ... plus this gap the erosion opens at each joint, pixels of the reduced image.
    min_cluster_quads : clusters of fewer quads are ground texture, not boards (ignored).
    cluster_border_margin : a cluster this close to the reduced image's edge is at the border
        (an incomplete one is "partial"), pixels of the reduced image.
    fallback_min_fraction : an incomplete cluster inside the image gets the
        findChessboardCorners retry when it has at least this fraction of the black squares.
    fallback_roi_pad : the retry's region is the cluster's box padded by this fraction of
        the box's longer side on every side.
    order_match_tolerance : an ordering hypothesis must land every corner within this
        fraction of half the median corner-to-corner distance ("ambiguous" otherwise).
    colour_box : half-side of the box averaging each square's grey level (ordering and
        contrast), fraction of the square side.
    subpix_max_iter : cornerSubPix iterations at most ...
    subpix_epsilon : ... or until a corner moves less than this, pixels.
    max_subpix_shift : cornerSubPix may move a corner at most this fraction of the square
        side ("ambiguous" otherwise).
    id_centre_box : half-side of the box averaging the grey at each ID circle's centre and
        the paper between circles, fraction of the circle's inner (white) radius.
    ring_points : points sampled around each ID circle's ring.
    ring_box : half-side of the box averaging each ring point, fraction of the ring width.
    min_ring_px : the rings are checked only when the ring width in the image is at least
        this, pixels.
    local_contrast : colours and ID bits judged against their neighbourhood (the squares
        sharing an edge, each circle's own surroundings); false: against the board's median
        black and white levels (the thesis's rule, section 5.3; fails under a shadow edge).
    paper_box : half-side of the box averaging the paper around each ID circle (local
        contrast), fraction of the paper gap between the circles and the board / sheet edge.
    interior_radius : the median of ``ring_points`` points at this fraction of the circle's
        inner radius must lie on the centre's side of the midpoint too (local contrast).
    ring_dark : a ring narrower than ``min_ring_px`` must darken the paper's level at its
        place by this fraction of the circle's contrast per pixel of its width (at most half
        the contrast) (local contrast).
    """

    candidate_max_width: int = 1296
    threshold_block: float = 0.08
    threshold_offset: float = 5.0
    min_quad_px: float = 5.0
    min_square_px: float = 12.0
    min_contrast: float = 30.0
    max_homography_rms: float = 1.0
    subpix_window: float = 0.3
    subpix_window_min: int = 3
    subpix_window_max: int = 21
    border_margin: float = 4.0
    bit_margin: float = 0.3
    fallback_chessboard: bool = True
    erode_px: int = 3
    max_quad_area: float = 0.25
    quad_approx_eps: tuple[float, ...] = (0.03, 0.05, 0.08)
    quad_area_ratio: tuple[float, float] = (0.8, 1.25)
    quad_max_side_ratio: float = 4.0
    link_tolerance: float = 0.25
    link_gap_px: float = 3.0
    min_cluster_quads: int = 3
    cluster_border_margin: float = 2.0
    fallback_min_fraction: float = 0.5
    fallback_roi_pad: float = 0.6
    order_match_tolerance: float = 0.3
    colour_box: float = 0.15
    subpix_max_iter: int = 50
    subpix_epsilon: float = 1e-3
    max_subpix_shift: float = 0.5
    id_centre_box: float = 0.35
    ring_points: int = 8
    ring_box: float = 0.25
    min_ring_px: float = 3.0
    local_contrast: bool = True
    paper_box: float = 0.3
    interior_radius: float = 0.6
    ring_dark: float = 0.1

    def __post_init__(self):
        checks = {
            "candidate_max_width": self.candidate_max_width >= 64,
            "threshold_block": 0.0 < self.threshold_block < 1.0,
            "min_quad_px": self.min_quad_px >= 2.0,
            "min_square_px": self.min_square_px > 0.0,
            "min_contrast": self.min_contrast >= 0.0,
            "max_homography_rms": self.max_homography_rms > 0.0,
            "subpix_window": self.subpix_window > 0.0,
            "subpix_window_min": 1 <= self.subpix_window_min <= self.subpix_window_max,
            "border_margin": self.border_margin >= 0.0,
            "bit_margin": 0.0 <= self.bit_margin < 1.0,
            "erode_px": self.erode_px >= 1,
            "max_quad_area": 0.0 < self.max_quad_area <= 1.0,
            "quad_approx_eps": len(self.quad_approx_eps) >= 1 and all(e > 0.0 for e in self.quad_approx_eps),
            "quad_area_ratio": (len(self.quad_area_ratio) == 2
                                and 0.0 < self.quad_area_ratio[0] <= 1.0 <= self.quad_area_ratio[1]),
            "quad_max_side_ratio": self.quad_max_side_ratio >= 1.0,
            "link_tolerance": self.link_tolerance > 0.0,
            "link_gap_px": self.link_gap_px >= 0.0,
            "min_cluster_quads": self.min_cluster_quads >= 1,
            "cluster_border_margin": self.cluster_border_margin >= 0.0,
            "fallback_min_fraction": 0.0 <= self.fallback_min_fraction <= 1.0,
            "fallback_roi_pad": self.fallback_roi_pad >= 0.0,
            "order_match_tolerance": self.order_match_tolerance > 0.0,
            "colour_box": self.colour_box > 0.0,
            "subpix_max_iter": self.subpix_max_iter >= 1,
            "subpix_epsilon": self.subpix_epsilon > 0.0,
            "max_subpix_shift": self.max_subpix_shift > 0.0,
            "id_centre_box": self.id_centre_box > 0.0,
            "ring_points": self.ring_points >= 3,
            "ring_box": self.ring_box > 0.0,
            "min_ring_px": self.min_ring_px >= 0.0,
            "paper_box": 0.0 < self.paper_box <= 0.5,
            "interior_radius": 0.0 < self.interior_radius < 1.0,
            "ring_dark": 0.0 <= self.ring_dark <= 1.0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ConfigError(f"detector.{bad[0]}: value {getattr(self, bad[0])!r} is out of range")


@dataclass(frozen=True)
class BoardDetection:
    """One landmark found in a frame.

    landmark_id : int, decoded from the ID circles.
    corners_px : ndarray (12, 2), the inner corners, spec order (k = 3 r + c), pixels
        (OpenCV convention: pixel (0, 0) centre at 0.0), distorted image coordinates.
    p_C : ndarray (3,), corner 0 in the camera frame C, metres (PnP).
    R_C_M : ndarray (3, 3), the landmark's own axes in C.
    square_px : float, smallest square side in the image, pixels.
    contrast : float, white minus black grey level on the board.
    reprojection_rms : float, PnP reprojection RMS, pixels.
    """

    landmark_id: int
    corners_px: np.ndarray
    p_C: np.ndarray
    R_C_M: np.ndarray
    square_px: float
    contrast: float
    reprojection_rms: float


@dataclass(frozen=True)
class FrameDetections:
    """Everything the detector found in one frame.

    boards : landmarks whose id is in the map; unknown : boards with an id not in the map
    (valid boards, not to be used); rejected : candidates rejected, count per reason.
    """

    boards: tuple[BoardDetection, ...] = ()
    unknown: tuple[BoardDetection, ...] = ()
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))


class _Reject(Exception):
    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


# --------------------------------------------------------------------------- geometry helpers
def board_geometry(landmarks) -> dict:
    """Grid and ID-row geometry of the landmark design in the landmark's own axes.

    Returns a dict with ``inner`` (cols, rows of inner corners), ``obj`` (n, 3) inner corners
    in metres, ``square`` (metres), ``circles`` (bits, 2) circle centres, ``r_inner`` and
    ``r_outer`` (metres), ``paper`` (bits - 1, 2) points between circles,
    ``squares_grid`` (cols*rows, 2) square centres in grid units and ``squares_black`` their
    expected colour, ``square_pairs`` (m, 2) indices (white, black) of the squares sharing an
    edge, ``circle_black`` (bits, 2) the black square nearest each circle (twice when one is),
    ``paper_gap`` (metres) the paper between the circles' rims and the board / sheet edge,
    ``circle_paper`` (bits, 2, 3) the paper points flanking each circle along the row (between
    circles, or as far out on the sheet's margin).
    """
    cols, rows = (int(v) for v in landmarks.squares)
    if (cols, rows) != artwork.BOARD_SQUARES or int(landmarks.id_bits) != artwork.ID_BITS:
        raise VisionError(
            f"landmarks.yaml: the detector reads the spec's design (squares {list(artwork.BOARD_SQUARES)}, "
            f"id_bits {artwork.ID_BITS}), got squares {list(landmarks.squares)}, id_bits {landmarks.id_bits}")
    s = float(landmarks.square_size)
    k = s * 1000.0 / artwork.SQUARE_MM                        # print scale
    centres = artwork.sheet_to_own(artwork.circle_centres_mm(), s)
    paper = 0.5 * (centres[:-1] + centres[1:])
    # square centres in grid units (c, r) and colour: square column i from the left, row j
    # from the top is black when i + j is even (top-left black, spec section 3)
    ii, jj = np.meshgrid(np.arange(cols), np.arange(rows), indexing="xy")
    c_grid = ii.ravel() - 0.5
    r_grid = (rows - 1 - jj.ravel()) - 0.5
    black = ((ii.ravel() + jj.ravel()) % 2 == 0)
    sq_idx = np.arange(cols * rows).reshape(rows, cols)
    pairs = [(a, b) for a, b in itertools.chain(zip(sq_idx[:, :-1].ravel(), sq_idx[:, 1:].ravel()),
                                                 zip(sq_idx[:-1].ravel(), sq_idx[1:].ravel()))]
    pairs = np.array([(a, b) if not black[a] else (b, a) for a, b in pairs])          # (white, black)
    sq_own = np.column_stack([c_grid, r_grid]) * s
    d = np.linalg.norm(centres[:, None] - sq_own[None], axis=2)
    d[:, ~black] = np.inf
    order = np.argsort(d, axis=1)
    nearest = np.where(np.isclose(d[np.arange(len(centres)), order[:, 1]], d[np.arange(len(centres)), order[:, 0]],
                                  rtol=1e-6)[:, None], order[:, :2], order[:, :1].repeat(2, axis=1))
    rim_mm = artwork.CIRCLE_ROW_MM - artwork.CIRCLE_DIAMETER_MM / 2.0
    gap_mm = min(rim_mm - (artwork.BOARD_ORIGIN_MM[1] + rows * artwork.SQUARE_MM),
                 artwork.SHEET_MM[1] - (artwork.CIRCLE_ROW_MM + artwork.CIRCLE_DIAMETER_MM / 2.0))
    step = centres[1] - centres[0]
    flanks = np.concatenate([centres[:1] - step, paper, centres[-1:] + step])        # (bits + 1, 2)
    circle_paper = np.stack([flanks[:-1], flanks[1:]], axis=1)
    return {
        "inner": (cols - 1, rows - 1),
        "obj": np.asarray(landmarks.corners_own(), float),
        "square": s,
        "circles": np.column_stack([centres, np.zeros(len(centres))]),
        "paper": np.column_stack([paper, np.zeros(len(paper))]),
        "r_outer": artwork.CIRCLE_DIAMETER_MM / 2.0 * k / 1000.0,
        "r_inner": (artwork.CIRCLE_DIAMETER_MM / 2.0 - artwork.RING_WIDTH_MM) * k / 1000.0,
        "squares_grid": np.column_stack([c_grid, r_grid]),
        "squares_black": black,
        "square_pairs": pairs,
        "circle_black": nearest,
        "paper_gap": gap_mm * k / 1000.0,
        "circle_paper": np.concatenate([circle_paper, np.zeros(circle_paper.shape[:2] + (1,))], axis=2),
    }


def _grid_points(inner) -> np.ndarray:
    """(n, 2) grid coordinates (c, r) of the inner corners, spec order k = ci * r + c."""
    ci, ri = inner
    r, c = np.divmod(np.arange(ci * ri), ci)
    return np.column_stack([c, r]).astype(float)


def _apply_h(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    p = np.column_stack([pts, np.ones(len(pts))]) @ H.T
    return p[:, :2] / p[:, 2:3]


def _box_mean(gray: np.ndarray, pts: np.ndarray, radius: float) -> np.ndarray:
    """Mean grey level in a (2 rad + 1)^2 box around each point (rounded to pixels)."""
    h, w = gray.shape
    rad = max(int(round(radius)), 1)
    out = np.empty(len(pts))
    for i, (x, y) in enumerate(np.rint(pts).astype(int)):
        x0, x1 = max(x - rad, 0), min(x + rad + 1, w)
        y0, y1 = max(y - rad, 0), min(y + rad + 1, h)
        out[i] = gray[y0:y1, x0:x1].mean() if x1 > x0 and y1 > y0 else np.nan
    return out


# --------------------------------------------------------------------------- candidates
def find_quads(small: np.ndarray, config: DetectorConfig) -> list[np.ndarray]:
    """Dark convex quadrilaterals (candidate black squares) in a reduced grayscale image.

    Returns a list of (4, 2) float arrays of vertex pixel coordinates on ``small``.
    """
    h, w = small.shape
    block = max(3, int(config.threshold_block * w) | 1)
    dark = cv2.adaptiveThreshold(small, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV,
                                 block, config.threshold_offset)
    dark = cv2.erode(dark, np.ones((config.erode_px, config.erode_px), np.uint8))   # split squares touching at corners
    contours, _ = cv2.findContours(dark, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    min_area = config.min_quad_px ** 2
    max_area = config.max_quad_area * h * w
    quads = []
    for cnt in contours:
        if len(cnt) < 4:
            continue
        x, y, bw, bh = cv2.boundingRect(cnt)
        if bw < config.min_quad_px or bh < config.min_quad_px or bw * bh > 4 * max_area:
            continue
        area = cv2.contourArea(cnt)
        if not min_area <= area <= max_area:
            continue
        peri = cv2.arcLength(cnt, True)
        approx = None
        for eps in config.quad_approx_eps:
            a = cv2.approxPolyDP(cnt, eps * peri, True)
            if len(a) == 4:
                approx = a
                break
            if len(a) < 4:
                break
        if approx is None or not cv2.isContourConvex(approx):
            continue
        q = approx.reshape(4, 2).astype(float)
        lo_ratio, hi_ratio = config.quad_area_ratio
        if cv2.contourArea(approx) < lo_ratio * area or cv2.contourArea(approx) > hi_ratio * area:
            continue
        sides = np.linalg.norm(q - q[[3, 0, 1, 2]], axis=1)
        if sides.min() < config.min_quad_px or sides.max() > config.quad_max_side_ratio * sides.min():
            continue
        quads.append(q)
    return quads


def cluster_quads(quads: list[np.ndarray],
                  config: DetectorConfig | None = None) -> list[tuple[list[int], np.ndarray]]:
    """Group quads that touch at a vertex (black squares of one board meet diagonally).

    Two vertices of different quads are linked when each is the other's nearest such vertex
    within the tolerance (``link_tolerance`` of the smaller quad's side plus the
    ``link_gap_px`` gap the erosion opens; ``config`` None: the defaults).  Vertices are
    bucketed on a grid, so the cost grows with the number of quads, not its square.

    Returns a list of ``(quad indices, corner points (m, 2))`` per cluster, the corner
    points being the midpoints of the linked vertex pairs.
    """
    config = config or DetectorConfig()
    n = len(quads)
    if n == 0:
        return []
    V = np.concatenate(quads)                               # (4n, 2)
    owner = np.repeat(np.arange(n), 4)
    side = np.array([np.sqrt(max(cv2.contourArea(q.astype(np.float32)), 1.0)) for q in quads])
    tol = (config.link_tolerance * side + config.link_gap_px)[owner]   # + the gap the erosion opens
    cell = float(tol.max())
    keys = np.floor(V / cell).astype(np.int64)
    buckets: dict[tuple[int, int], list[int]] = {}
    for i, (kx, ky) in enumerate(keys.tolist()):
        buckets.setdefault((kx, ky), []).append(i)
    nearest = np.full(len(V), -1)
    for i, (kx, ky) in enumerate(keys.tolist()):
        cand = [j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for j in buckets.get((kx + dx, ky + dy), ())
                if owner[j] != owner[i]]
        if not cand:
            continue
        cand = np.asarray(cand)
        d = np.hypot(*(V[cand] - V[i]).T)
        ok = d < np.minimum(tol[i], tol[cand])
        if ok.any():
            nearest[i] = cand[ok][np.argmin(d[ok])]
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    pairs = [(a, b) for a, b in enumerate(nearest.tolist()) if b > a and nearest[b] == a]
    for a, b in pairs:
        ra, rb = find(owner[a]), find(owner[b])
        if ra != rb:
            parent[ra] = rb
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    root_of_pair = [find(owner[a]) for a, _ in pairs]
    out = []
    for r, members in groups.items():
        pts = np.array([0.5 * (V[a] + V[b]) for (a, b), ra in zip(pairs, root_of_pair) if ra == r])
        out.append((sorted(members), pts.reshape(-1, 2)))
    return out


def _chessboard_in_roi(small: np.ndarray, quads: list[np.ndarray], inner, pad_fraction: float) -> np.ndarray | None:
    """Second chance for an incomplete cluster: findChessboardCorners on its region only
    (the quads' box padded by ``pad_fraction`` of its longer side)."""
    pts = np.concatenate(quads)
    lo, hi = pts.min(0), pts.max(0)
    pad = pad_fraction * (hi - lo).max()
    h, w = small.shape
    x0, y0 = (max(int(v), 0) for v in lo - pad)
    x1, y1 = int(min(hi[0] + pad, w)), int(min(hi[1] + pad, h))
    roi = small[y0:y1, x0:x1]
    if roi.size == 0:
        return None
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(roi, inner, flags=flags)
    if not found:
        return None
    return corners.reshape(-1, 2).astype(float) + [x0, y0]


# --------------------------------------------------------------------------- ordering
def _max_area_quad(pts: np.ndarray) -> np.ndarray:
    """Indices (4,) of the points spanning the largest convex quadrilateral, in hull order."""
    hull = cv2.convexHull(pts.astype(np.float32), returnPoints=False).ravel()
    if len(hull) < 4:
        raise _Reject("ambiguous")
    best, best_area = None, -1.0
    for combo in itertools.combinations(range(len(hull)), 4):
        idx = hull[list(combo)]
        area = abs(cv2.contourArea(pts[idx].astype(np.float32)))
        if area > best_area:
            best, best_area = idx, area
    return best


def order_corners(pts: np.ndarray, gray: np.ndarray, geom: dict,
                  config: DetectorConfig | None = None) -> np.ndarray:
    """Order unordered inner corners into the spec's order, for any in-plane rotation.

    Parameters
    ----------
    pts : ndarray (12, 2), the board's inner corners, any order, full-resolution pixels.
    gray : ndarray (H, W) uint8, the full-resolution frame (for the square colours).
    geom : dict from :func:`board_geometry`.
    config : DetectorConfig (``order_match_tolerance``, ``colour_box``); None: the defaults.

    Returns
    -------
    corners : ndarray (12, 2) in spec order.
    Raises ``_Reject('ambiguous')`` when no rotation fits or the colours give no order, and
    ``_Reject('partial')`` when a board square lies off the image.
    """
    config = config or DetectorConfig()
    inner = geom["inner"]
    grid = _grid_points(inner)
    n = len(grid)
    if len(pts) != n:
        raise _Reject("ambiguous")
    quad = _max_area_quad(pts)
    ci, ri = inner[0] - 1, inner[1] - 1
    grid_quad = np.array([[0, 0], [ci, 0], [ci, ri], [0, ri]], np.float32)
    spacing = np.median(np.linalg.norm(pts[:, None] - pts[None], axis=2)[np.triu_indices(n, 1)]) / 2.0
    hyps = []
    for start in range(4):
        for direction in (1, -1):
            img_quad = pts[[quad[(start + direction * k) % 4] for k in range(4)]].astype(np.float32)
            H = cv2.getPerspectiveTransform(grid_quad, img_quad)
            pred = _apply_h(H, grid)
            d = np.linalg.norm(pred[:, None] - pts[None], axis=2)
            match = d.argmin(axis=1)
            if len(set(match.tolist())) != n or d[np.arange(n), match].max() > config.order_match_tolerance * spacing:
                continue
            # handedness: own x to the image right, own y up the image for a face-up print
            # seen from the front (image y down) -> negative cross product, never mirrored
            c0, cx, cy = _apply_h(H, np.array([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0]]))
            ex, ey = cx - c0, cy - c0
            if ex[0] * ey[1] - ex[1] * ey[0] >= 0:
                continue
            hyps.append((H, pts[match]))
    if not hyps:
        raise _Reject("ambiguous")
    best = None
    for H, ordered in hyps:
        c = _apply_h(H, geom["squares_grid"])
        side = np.min(np.linalg.norm(np.diff(ordered.reshape(inner[1], inner[0], 2), axis=1), axis=2))
        v = _box_mean(gray, c, config.colour_box * side)
        if np.isnan(v).any():
            raise _Reject("partial")                    # an outer square off the image: board cut
        if config.local_contrast:                       # each white square against its black neighbours
            score = float(np.median(v[geom["square_pairs"][:, 0]] - v[geom["square_pairs"][:, 1]]))
        else:
            score = v[~geom["squares_black"]].mean() - v[geom["squares_black"]].mean()   # white - black
        if best is None or score > best[0]:
            best = (score, ordered)
    score, ordered = best
    if not score > 0:                                   # no colour order
        raise _Reject("ambiguous")
    return ordered


# --------------------------------------------------------------------------- detector
class Detector:
    """Finds every landmark in frames of one camera and one landmark map.

    Parameters
    ----------
    camera : fgloc.flight.Camera (K, dist, image_size).
    landmarks : fgloc.flight.LandmarkMap (square size, design, known ids).
    config : DetectorConfig or None for the defaults.
    """

    def __init__(self, camera, landmarks, config: DetectorConfig | None = None):
        self.camera = camera
        self.landmarks = landmarks
        self.config = config or DetectorConfig()
        self.geom = board_geometry(landmarks)
        self.known_ids = {int(lm.id) for lm in landmarks.landmarks}
        self.K = np.asarray(camera.K, float)
        self.dist, self.model = camera_model.lens(camera)

    # ------------------------------------------------------------------ public
    def detect(self, image: np.ndarray) -> FrameDetections:
        """Detect every landmark in ``image`` ((H, W) uint8 gray or (H, W, 3) BGR).

        Raises VisionError when the image size differs from camera.yaml.
        """
        gray = _as_gray(image)
        h, w = gray.shape
        if (w, h) != tuple(int(v) for v in self.camera.image_size):
            raise VisionError(f"image is {w}x{h} pixels, camera.yaml says "
                              f"{self.camera.image_size[0]}x{self.camera.image_size[1]}")
        cfg = self.config
        f = max(1.0, w / cfg.candidate_max_width)
        if f > 1.0:
            small = cv2.resize(gray, (int(round(w / f)), int(round(h / f))), interpolation=cv2.INTER_AREA)
            sx, sy = w / small.shape[1], h / small.shape[0]
        else:
            small, sx, sy = gray, 1.0, 1.0
        to_full = lambda p: (p + 0.5) * [sx, sy] - 0.5   # noqa: E731  (pixel-centre convention)
        quads = find_quads(small, cfg)
        n_inner = self.geom["inner"][0] * self.geom["inner"][1]
        n_black = int(np.count_nonzero(self.geom["squares_black"]))       # 10 black squares
        rejected = dict.fromkeys(REJECT_REASONS, 0)
        boards, unknown = [], []
        for members, pts in cluster_quads(quads, cfg):
            if len(members) < cfg.min_cluster_quads:
                continue                                    # ground texture, not a board
            mq = [quads[i] for i in members]
            near_border = _near_border(np.concatenate(mq), small.shape, cfg.cluster_border_margin)
            try:
                if len(members) != n_black or len(pts) != n_inner:
                    # second chance for a cluster well inside the image, or one with extra
                    # quads (ground texture touching the board); a short cluster at the
                    # border is a partial board whatever findChessboardCorners would say
                    retry = len(members) >= n_black or (len(members) >= cfg.fallback_min_fraction * n_black
                                                        and not near_border)
                    cand = (_chessboard_in_roi(small, mq, self.geom["inner"], cfg.fallback_roi_pad)
                            if cfg.fallback_chessboard and retry else None)
                    if cand is None:
                        raise _Reject("partial" if near_border else "ambiguous")
                    pts = cand
                det = self._board(gray, to_full(pts))
            except _Reject as r:
                rejected["partial" if near_border and r.reason == "ambiguous" else r.reason] += 1
                continue
            if any(np.linalg.norm(det.corners_px[0] - b.corners_px[0]) < det.square_px
                   for b in boards + unknown):
                continue                                    # the same board twice
            (boards if det.landmark_id in self.known_ids else unknown).append(det)
        return FrameDetections(tuple(boards), tuple(unknown), rejected)

    # ------------------------------------------------------------------ one board
    def _board(self, gray: np.ndarray, pts: np.ndarray) -> BoardDetection:
        cfg, geom = self.config, self.geom
        h, w = gray.shape
        ci, ri = geom["inner"]
        if _near_border(pts, gray.shape, cfg.border_margin):
            raise _Reject("partial")
        ordered = order_corners(pts, gray, geom, cfg)
        grid = ordered.reshape(ri, ci, 2)
        side = min(np.linalg.norm(np.diff(grid, axis=0), axis=2).min(),
                   np.linalg.norm(np.diff(grid, axis=1), axis=2).min())
        if side < cfg.min_square_px:
            raise _Reject("too_small")
        win = int(np.clip(round(cfg.subpix_window * side), cfg.subpix_window_min, cfg.subpix_window_max))
        if _near_border(ordered, gray.shape, win + cfg.border_margin):
            raise _Reject("partial")
        corners = self._refine(gray, ordered, win, side)
        fit = self._plane_fit(corners)                  # 12 corners of one flat board
        if cfg.local_contrast and (fit is None or fit[2] > cfg.max_homography_rms):
            # a shadow edge through a corner's window pulls cornerSubPix towards it; in the
            # logarithm of the light the shadow is a step of log(1 - darkening), small beside
            # the ink's log(paper / ink), and the board's own corners do not move: the
            # refinement of the two that fits the plane better
            x0, y0 = np.maximum(np.floor(ordered.min(0)) - win - 2, 0).astype(int)
            x1, y1 = (np.minimum(np.ceil(ordered.max(0)) + win + 3, [w, h])).astype(int)
            log_light = np.log1p(gray[y0:y1, x0:x1].astype(np.float32))
            try:
                corners_log = self._refine(log_light, ordered - [x0, y0], win, side) + [x0, y0]
                fit_log = self._plane_fit(corners_log)
            except _Reject:
                fit_log = None
            if fit_log is not None and (fit is None or fit_log[1] < fit[1]):
                corners, fit = corners_log, fit_log
        if fit is None or fit[1] > cfg.max_homography_rms:
            raise _Reject("ambiguous")
        Hg = fit[0]
        # board colours from the refined geometry
        sq = _apply_h(Hg, geom["squares_grid"])
        sq = camera_model.distort_pixels(sq, self.camera)
        v = _box_mean(gray, sq, cfg.colour_box * side)
        if np.isnan(v).any():
            # an outer square off the image: the board is cut (and a NaN black/white level
            # would pass every check below and read every ID bit as 0)
            raise _Reject("partial")
        if cfg.local_contrast:
            # each white square brighter than every black square it shares an edge with; the
            # board's contrast the median of those differences (a shadow edge across the board
            # darkens both squares of a pair alike, the board's extreme levels it does not)
            diff = v[geom["square_pairs"][:, 0]] - v[geom["square_pairs"][:, 1]]
            contrast = float(np.median(diff))
            if contrast < cfg.min_contrast:
                raise _Reject("low_contrast")
            if diff.min() <= 0:
                raise _Reject("ambiguous")
        else:
            blk, wht = v[geom["squares_black"]], v[~geom["squares_black"]]
            black, white = float(np.median(blk)), float(np.median(wht))
            contrast = white - black
            if contrast < cfg.min_contrast:
                raise _Reject("low_contrast")
            if wht.min() - blk.max() <= 0:
                raise _Reject("ambiguous")
        # PnP with the calibration's distortion -> corner 0 in C
        pose = solve_pnp(corners, geom["obj"], self.K, self.dist, model=self.model)
        if pose is None:
            raise _Reject("ambiguous")
        R_C_M, p_C, rms = pose.R_C_O, pose.t_C, pose.rms_px
        if cfg.local_contrast:
            landmark_id = self._read_id_local(gray, R_C_M, p_C, v, side)
        else:
            landmark_id = self._read_id(gray, R_C_M, p_C, black, white, side)
        return BoardDetection(landmark_id, corners, np.asarray(p_C, float), np.asarray(R_C_M, float),
                              float(side), float(contrast), float(rms))

    def _refine(self, image, ordered, win, side) -> np.ndarray:
        """cornerSubPix of the ordered corners on ``image``; a corner moved further than
        ``max_subpix_shift`` of the square side rejects the board."""
        cfg = self.config
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, cfg.subpix_max_iter, cfg.subpix_epsilon)
        refined = cv2.cornerSubPix(image, ordered.astype(np.float32).reshape(-1, 1, 2), (win, win), (-1, -1), crit)
        corners = refined.reshape(-1, 2).astype(float)
        if np.linalg.norm(corners - ordered, axis=1).max() > cfg.max_subpix_shift * side:
            raise _Reject("ambiguous")
        return corners

    def _plane_fit(self, corners):
        """(homography from the grid to the corners in undistorted pixels, RMS and largest
        corner residual about it, pixels), or None when it cannot be fitted."""
        grid = _grid_points(self.geom["inner"])
        und = camera_model.undistort_pixels(corners, self.camera)
        if not np.all(np.isfinite(und)):
            return None
        Hg, _ = cv2.findHomography(grid, und, 0)
        if Hg is None:
            return None
        r = np.linalg.norm(_apply_h(Hg, grid) - und, axis=1)
        return Hg, float(np.sqrt(np.mean(r ** 2))), float(r.max())

    def _project(self, R_C_M, p_C, pts_M):
        return project_landmark(R_C_M, p_C, np.asarray(pts_M, float).reshape(-1, 3), self.K, self.dist, self.model)

    def _read_id(self, gray, R_C_M, p_C, black, white, side) -> int:
        """Thesis section 5.3: each circle's centre compared with the board's black/white
        levels; here also the ring of every 0-circle and the paper between circles."""
        cfg, geom = self.config, self.geom
        centres = self._project(R_C_M, p_C, geom["circles"])
        r_px = side * geom["r_outer"] / geom["square"]
        if _near_border(centres, gray.shape, r_px + cfg.border_margin):
            raise _Reject("partial")
        mid, half = 0.5 * (black + white), 0.5 * (white - black)
        need = cfg.bit_margin * half
        rad = max(1.0, cfg.id_centre_box * side * geom["r_inner"] / geom["square"])
        c_val = _box_mean(gray, centres, rad)
        paper = _box_mean(gray, self._project(R_C_M, p_C, geom["paper"]), rad)
        # ring of each circle: ring_points points at the ring's mid radius
        r_ring = 0.5 * (geom["r_outer"] + geom["r_inner"])
        ang = np.arange(cfg.ring_points) * (2.0 * np.pi) / cfg.ring_points
        ring_pts = (geom["circles"][:, None, :] + r_ring * np.stack([np.cos(ang), np.sin(ang), 0 * ang], -1)[None])
        ring = self._project(R_C_M, p_C, ring_pts.reshape(-1, 3))
        ring_rad = max(1.0, cfg.ring_box * side * (geom["r_outer"] - geom["r_inner"]) / geom["square"])
        ring_val = _box_mean(gray, ring, ring_rad).reshape(len(centres), -1)
        if np.any(np.abs(c_val - mid) < need) or np.any(paper - mid < need):
            raise _Reject("ambiguous")
        ring_px = side * (geom["r_outer"] - geom["r_inner"]) / geom["square"]
        if ring_px >= cfg.min_ring_px and np.any(np.median(ring_val, axis=1) - mid > -need):
            raise _Reject("ambiguous")                  # no circle there (resolved rings only)
        bits = (c_val < mid).astype(int)
        return artwork.id_from_bits(bits)

    def _read_id_local(self, gray, R_C_M, p_C, squares, side) -> int:
        """Each circle's centre against its own surroundings: white is the median of the paper
        around the circle (8 points in the gap between its rim and the board / sheet edge, and
        the paper flanking it along the row), black its ring's median (when the ring is
        resolved) or the nearest black square.  The paper around the circle has its majority
        on the centre's side of any straight shadow edge, so the levels are those of the
        centre's light.  Rejected ("ambiguous"): less than ``min_contrast`` between a circle's
        white and black (no ring, no paper: glare, an object), an unresolved ring that does
        not darken its place (``ring_dark``), a centre (or the median of points around it
        inside the circle) within ``bit_margin`` of its midpoint, paper between two circles
        not brighter than one of their midpoints."""
        cfg, geom = self.config, self.geom
        n_bits = len(geom["circles"])
        px_per_m = side / geom["square"]
        centres = self._project(R_C_M, p_C, geom["circles"])
        if _near_border(centres, gray.shape, px_per_m * (geom["r_outer"] + geom["paper_gap"]) + cfg.border_margin):
            raise _Reject("partial")
        rad = max(1.0, cfg.id_centre_box * px_per_m * geom["r_inner"])
        c_val = _box_mean(gray, centres, rad)
        ang = np.arange(cfg.ring_points) * (2.0 * np.pi) / cfg.ring_points
        unit = np.stack([np.cos(ang), np.sin(ang), 0 * ang], -1)[None]                # (1, points, 3)
        # white: paper around each circle, mid-gap, and the paper flanking it along the row
        r_paper = geom["r_outer"] + 0.5 * geom["paper_gap"]
        around = self._project(R_C_M, p_C, (geom["circles"][:, None, :] + r_paper * unit).reshape(-1, 3))
        paper_rad = max(1.0, cfg.paper_box * px_per_m * geom["paper_gap"])
        around_val = _box_mean(gray, around, paper_rad).reshape(n_bits, -1)
        flank_val = _box_mean(gray, self._project(R_C_M, p_C, geom["circle_paper"].reshape(-1, 3)), rad).reshape(n_bits, 2)
        white = np.median(np.concatenate([around_val, flank_val], axis=1), axis=1)
        # black: the ring when resolved, else the nearest black square(s) of the board; an
        # unresolved ring must still darken its place by ring_dark per pixel of its width
        # (against the paper around it or a white centre, whichever is brighter: the paper
        # samples of a small circle touch its ring and the sheet's edge)
        ring_px = px_per_m * (geom["r_outer"] - geom["r_inner"])
        r_ring = 0.5 * (geom["r_outer"] + geom["r_inner"])
        ring = self._project(R_C_M, p_C, (geom["circles"][:, None, :] + r_ring * unit).reshape(-1, 3))
        ring_val = np.median(_box_mean(gray, ring, max(1.0, cfg.ring_box * ring_px)).reshape(n_bits, -1), axis=1)
        resolved = ring_px >= cfg.min_ring_px
        black = ring_val if resolved else squares[geom["circle_black"]].mean(axis=1)
        if not np.all(np.isfinite(np.concatenate([c_val, white, black, ring_val]))):
            raise _Reject("partial")
        lit = np.maximum(white, c_val)
        if not resolved and np.any(lit - ring_val < min(cfg.ring_dark * ring_px, 0.5) * (lit - black)):
            raise _Reject("ambiguous")                  # no ring there: glare over the circle
        if np.any(white - black < cfg.min_contrast):
            raise _Reject("ambiguous")                  # no contrast around a circle (glare, dark)
        mid, need = 0.5 * (black + white), cfg.bit_margin * 0.5 * (white - black)
        if np.any(np.abs(c_val - mid) < need):
            raise _Reject("ambiguous")
        # the interior agrees with the centre (a glint inside a black circle is not a white one)
        inner = self._project(R_C_M, p_C, (geom["circles"][:, None, :]
                                           + cfg.interior_radius * geom["r_inner"] * unit).reshape(-1, 3))
        inner_val = np.median(_box_mean(gray, inner, 1.0).reshape(n_bits, -1), axis=1)
        if np.any((inner_val - mid) * np.sign(c_val - mid) < need):
            raise _Reject("ambiguous")
        between = flank_val[1:, 0]                      # paper between circles i and i + 1
        if np.any(between - np.minimum(mid[:-1], mid[1:]) < np.minimum(need[:-1], need[1:])):
            raise _Reject("ambiguous")                  # the circles run together
        bits = (c_val < mid).astype(int)
        return artwork.id_from_bits(bits)


# --------------------------------------------------------------------------- small helpers
def _as_gray(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f"image: expected uint8, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise ValueError(f"image: expected (H, W) or (H, W, 3), got shape {image.shape}")
    return image


def _near_border(pts: np.ndarray, shape, margin: float) -> bool:
    h, w = shape[:2]
    return bool(np.any(pts[:, 0] < margin) or np.any(pts[:, 1] < margin)
                or np.any(pts[:, 0] > w - 1 - margin) or np.any(pts[:, 1] > h - 1 - margin))


def detect_frame(image: np.ndarray, camera, landmarks, config: DetectorConfig | None = None) -> FrameDetections:
    """Detect every landmark in one frame (convenience wrapper around :class:`Detector`)."""
    return Detector(camera, landmarks, config).detect(image)
