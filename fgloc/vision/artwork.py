"""The printable landmark: the spec's design as geometry, a raster and a vector PDF.

Flight-format spec, section 3 (A3 portrait, 297 x 420 mm):

- board of 4 x 5 squares of 70 mm, its top-left corner at (8.5, 10) mm from the sheet's
  top-left corner, top-left square black, colours alternating;
- an ID row of 4 circles of 40 mm diameter, centres 390 mm below the top edge, under the
  centres of the board columns; bit b is under column b from the left (MSB on the right,
  thesis eq. 5.1); 1 = filled black, 0 = white with a 4 mm black outline;
- corner 0 is the bottom-left inner corner; the landmark's own axes have their origin there,
  x to the right, y up the sheet; inner corner ``k = 3 r + c`` is at ``(c s, r s, 0)``.

Sheet coordinates ("sheet mm") are millimetres from the sheet's top-left corner, x to the
right, y *down* the sheet (as a printed page is read).  Everything else (raster, PDF,
renderer texture, detector) is derived from :func:`design`, so there is one source of truth.

Decision where the spec is silent: the 4 mm outline of a 0-circle lies *inside* the 40 mm
diameter (outer radius 20 mm, inner radius 16 mm), so every circle has the same footprint.

Rasters use OpenCV's pixel-centre convention: pixel ``(u, v)`` covers
``[u, u+1) x [v, v+1)`` pixel units and its centre is at pixel coordinate ``(u, v)``; a sheet
point at ``x`` mm is at pixel coordinate ``u = x * dpi / 25.4 - 0.5``.  Square edges are
anti-aliased by their exact pixel-area coverage; circle edges by the signed distance of the
pixel centre (exact to well below 1/255 for 40 mm circles at any printable dpi).

Print marks (not part of the spec's design, so neither the renderer's texture nor the
detector sees them): the id in 7-segment digits and a 100 mm scale bar in the bottom margin,
below the ID row, drawn in the PDF and the PNG so a print can be checked with a ruler.

Only numpy and zlib are used here: the PNG and PDF writers are small and hand-written (the
PNG carries a pHYs chunk so it prints at true scale).
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgloc.atomic import write_bytes

# --------------------------------------------------------------------------- spec section 3
SHEET_MM = (297.0, 420.0)            #: width, height of the A3 portrait sheet, mm
SQUARE_MM = 70.0                     #: board square edge, mm
BOARD_SQUARES = (4, 5)               #: columns, rows of squares
BOARD_ORIGIN_MM = (8.5, 10.0)        #: board's top-left corner on the sheet, mm
CIRCLE_DIAMETER_MM = 40.0            #: ID circle diameter, mm
CIRCLE_ROW_MM = 390.0                #: ID circle centres below the top edge, mm
RING_WIDTH_MM = 4.0                  #: black outline of a 0-circle, mm (inside the diameter)
ID_BITS = 4                          #: number of ID circles
MM_PER_INCH = 25.4
PT_PER_MM = 72.0 / MM_PER_INCH       #: PDF points per millimetre

_INNER = (BOARD_SQUARES[0] - 1, BOARD_SQUARES[1] - 1)   # 3 x 4 inner corners


@dataclass(frozen=True)
class Circle:
    """One ID circle in sheet mm: centre, outer radius, and inner radius of the white
    hole (0 for a filled 1-bit)."""

    cx: float
    cy: float
    r_outer: float
    r_inner: float

    @property
    def filled(self) -> bool:
        return self.r_inner == 0.0


@dataclass(frozen=True)
class SheetDesign:
    """The artwork of one landmark, in sheet mm (x right, y down from the top-left).

    Attributes
    ----------
    landmark_id : int
    size_mm : (2,) tuple, width and height of the sheet
    black_squares : ndarray (n, 4), x, y, w, h of every black board square
    circles : tuple of Circle, bit 0 first (left to right)
    corners_mm : ndarray (12, 2), the inner corners in the spec's order k = 3 r + c
    """

    landmark_id: int
    size_mm: tuple[float, float]
    black_squares: np.ndarray
    circles: tuple[Circle, ...]
    corners_mm: np.ndarray


def _check_id(landmark_id) -> int:
    if isinstance(landmark_id, bool) or not isinstance(landmark_id, (int, np.integer)):
        raise ValueError(f"landmark_id: expected an integer, got {landmark_id!r}")
    if not 0 <= int(landmark_id) < 2 ** ID_BITS:
        raise ValueError(f"landmark_id: expected 0..{2 ** ID_BITS - 1} ({ID_BITS} id bits), got {landmark_id}")
    return int(landmark_id)


def id_bits(landmark_id: int) -> tuple[int, ...]:
    """The ID circles' bits, bit 0 (leftmost circle) first: ``id = sum(2**b * bit_b)``
    (thesis eq. 5.1)."""
    landmark_id = _check_id(landmark_id)
    return tuple((landmark_id >> b) & 1 for b in range(ID_BITS))


def id_from_bits(bits) -> int:
    """Inverse of :func:`id_bits`: bits, leftmost circle first -> id (thesis eq. 5.1)."""
    return int(sum(int(bool(v)) << b for b, v in enumerate(bits)))


def inner_corners_mm() -> np.ndarray:
    """(12, 2) inner corners in sheet mm, spec order: ``k = 3 r + c``, corner 0 bottom-left,
    c to the right, r up the sheet."""
    r, c = np.divmod(np.arange(_INNER[0] * _INNER[1]), _INNER[0])
    x = BOARD_ORIGIN_MM[0] + SQUARE_MM * (c + 1)
    y = BOARD_ORIGIN_MM[1] + SQUARE_MM * (_INNER[1] - r)
    return np.stack([x, y], axis=1).astype(float)


def circle_centres_mm() -> np.ndarray:
    """(4, 2) ID circle centres in sheet mm, bit 0 first."""
    b = np.arange(ID_BITS)
    x = BOARD_ORIGIN_MM[0] + SQUARE_MM * (b + 0.5)
    return np.stack([x, np.full(ID_BITS, CIRCLE_ROW_MM)], axis=1)


def corner0_mm() -> np.ndarray:
    """(2,) corner 0 (the landmark's own origin) in sheet mm."""
    return inner_corners_mm()[0]


def design(landmark_id: int) -> SheetDesign:
    """The spec's artwork of ``landmark_id`` (0..15) as geometry in sheet mm."""
    bits = id_bits(landmark_id)
    cols, rows = BOARD_SQUARES
    squares = [
        (BOARD_ORIGIN_MM[0] + SQUARE_MM * i, BOARD_ORIGIN_MM[1] + SQUARE_MM * j, SQUARE_MM, SQUARE_MM)
        for j in range(rows) for i in range(cols) if (i + j) % 2 == 0   # top-left square black
    ]
    r = CIRCLE_DIAMETER_MM / 2.0
    circles = tuple(
        Circle(float(cx), float(cy), r, 0.0 if bit else r - RING_WIDTH_MM)
        for (cx, cy), bit in zip(circle_centres_mm(), bits)
    )
    return SheetDesign(int(landmark_id), SHEET_MM, np.array(squares, float), circles, inner_corners_mm())


# --------------------------------------------------------------------------- print marks
MARK_STROKE_MM = 0.6                 #: line width of the print marks, mm
MARK_TOP_MM = 413.5                  #: top of the digits, mm from the sheet's top edge (ID row ends at 410)
DIGIT_SIZE_MM = (2.5, 4.0)           #: width, height of one 7-segment digit
SCALE_BAR_MM = (150.0, 250.0)        #: x from, to of the 100 mm scale bar
_SEGMENTS = {"a": ((0, 0), (1, 0)), "b": ((1, 0), (1, 0.5)), "c": ((1, 0.5), (1, 1)), "d": ((0, 1), (1, 1)),
             "e": ((0, 0.5), (0, 1)), "f": ((0, 0), (0, 0.5)), "g": ((0, 0.5), (1, 0.5))}
SEVEN_SEGMENT = {"0": "abcdef", "1": "bc", "2": "abged", "3": "abgcd", "4": "fgbc", "5": "afgcd", "6": "afgedc",
                 "7": "abc", "8": "abcdefg", "9": "abcdfg"}


def _digits(text: str, x0: float, y0: float) -> list[tuple[float, float, float, float]]:
    w, h = DIGIT_SIZE_MM
    out = []
    for i, ch in enumerate(text):
        x = x0 + i * (w + 1.5)
        for seg in SEVEN_SEGMENT[ch]:
            (a, b), (c, d) = _SEGMENTS[seg]
            out.append((x + a * w, y0 + b * h, x + c * w, y0 + d * h))
    return out


def print_marks(landmark_id: int) -> np.ndarray:
    """(n, 4) strokes ``x0, y0, x1, y1`` in sheet mm: the id in digits at the bottom left and a
    100 mm scale bar (end and middle ticks, labelled 100) at the bottom."""
    landmark_id = _check_id(landmark_id)
    y_mid = MARK_TOP_MM + DIGIT_SIZE_MM[1] / 2
    x0, x1 = SCALE_BAR_MM
    strokes = _digits(str(landmark_id), BOARD_ORIGIN_MM[0] + 1.0, MARK_TOP_MM)
    strokes += [(x0, y_mid, x1, y_mid), (x0, MARK_TOP_MM, x0, MARK_TOP_MM + DIGIT_SIZE_MM[1]),
                (x1, MARK_TOP_MM, x1, MARK_TOP_MM + DIGIT_SIZE_MM[1]),
                (0.5 * (x0 + x1), MARK_TOP_MM + 1.0, 0.5 * (x0 + x1), MARK_TOP_MM + DIGIT_SIZE_MM[1] - 1.0)]
    strokes += _digits(str(int(round(x1 - x0))), x1 + 3.0, MARK_TOP_MM)
    return np.asarray(strokes, float)


# --------------------------------------------------------------------------- sheet <-> own axes
def sheet_to_own(xy_mm, square_size: float = SQUARE_MM / 1000.0) -> np.ndarray:
    """Sheet mm (..., 2) -> the landmark's own axes (..., 2), metres.

    ``square_size`` (metres) scales the printed design: the sheet is printed at
    ``square_size / 0.070`` times true size (1 for the spec's landmark).
    """
    xy = np.asarray(xy_mm, dtype=float)
    k = square_size * 1000.0 / SQUARE_MM
    o = corner0_mm()
    return np.stack([(xy[..., 0] - o[0]), (o[1] - xy[..., 1])], axis=-1) * (k / 1000.0)


def own_to_sheet(xy_own, square_size: float = SQUARE_MM / 1000.0) -> np.ndarray:
    """Inverse of :func:`sheet_to_own`: own axes (..., 2) metres -> sheet mm (..., 2)."""
    xy = np.asarray(xy_own, dtype=float)
    k = square_size * 1000.0 / SQUARE_MM
    o = corner0_mm()
    return np.stack([o[0] + xy[..., 0] * 1000.0 / k, o[1] - xy[..., 1] * 1000.0 / k], axis=-1)


def sheet_outline_own(square_size: float = SQUARE_MM / 1000.0) -> np.ndarray:
    """(4, 2) the sheet's corners (top-left, top-right, bottom-right, bottom-left as printed)
    in the landmark's own axes, metres."""
    w, h = SHEET_MM
    return sheet_to_own(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]), square_size)


def own_to_pixel_matrix(dpi: float, square_size: float = SQUARE_MM / 1000.0) -> np.ndarray:
    """(3, 3) affine map from the landmark's own axes (metres, homogeneous) to pixel
    coordinates of :func:`landmark_image` at ``dpi`` (OpenCV pixel-centre convention)."""
    ppm = dpi / MM_PER_INCH
    k = square_size * 1000.0 / SQUARE_MM
    o = corner0_mm()
    s = 1000.0 / k * ppm
    return np.array([[s, 0.0, o[0] * ppm - 0.5], [0.0, -s, o[1] * ppm - 0.5], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- raster
def raster_size(dpi: float = 300) -> tuple[int, int]:
    """(width, height) in pixels of the sheet at ``dpi``."""
    ppm = dpi / MM_PER_INCH
    return int(round(SHEET_MM[0] * ppm)), int(round(SHEET_MM[1] * ppm))


def _interval_coverage(a: float, b: float, n: int, ppm: float) -> np.ndarray:
    """(n,) fraction of each pixel [i/ppm, (i+1)/ppm) mm covered by the interval [a, b] mm."""
    lo = np.arange(n) / ppm
    return np.clip(np.minimum(b, lo + 1.0 / ppm) - np.maximum(a, lo), 0.0, None) * ppm


def _disc_coverage(d_px: np.ndarray, r_px: float) -> np.ndarray:
    """Coverage of a pixel whose centre is ``d_px`` from the centre of a disc of radius
    ``r_px`` (signed-distance anti-aliasing)."""
    return np.clip(r_px - d_px + 0.5, 0.0, 1.0)


def ink_coverage(landmark_id: int, dpi: float = 300) -> np.ndarray:
    """(H, W) float32 fraction of every pixel covered by black ink, at ``dpi``."""
    if not np.isfinite(dpi) or dpi <= 0:
        raise ValueError(f"dpi: expected a positive number, got {dpi!r}")
    art = design(landmark_id)
    ppm = dpi / MM_PER_INCH
    W, H = raster_size(dpi)
    cols, rows = BOARD_SQUARES
    x0, y0 = BOARD_ORIGIN_MM
    # exact area coverage of the axis-aligned squares: black = Cy^T M Cx
    Cx = np.stack([_interval_coverage(x0 + SQUARE_MM * i, x0 + SQUARE_MM * (i + 1), W, ppm) for i in range(cols)])
    Cy = np.stack([_interval_coverage(y0 + SQUARE_MM * j, y0 + SQUARE_MM * (j + 1), H, ppm) for j in range(rows)])
    M = ((np.arange(rows)[:, None] + np.arange(cols)[None, :]) % 2 == 0).astype(np.float32)
    ink = Cy.T.astype(np.float32) @ (M @ Cx.astype(np.float32))
    for c in art.circles:
        r_px = c.r_outer * ppm
        cu, cv = c.cx * ppm - 0.5, c.cy * ppm - 0.5
        u0, u1 = max(int(np.floor(cu - r_px - 2)), 0), min(int(np.ceil(cu + r_px + 2)), W - 1)
        v0, v1 = max(int(np.floor(cv - r_px - 2)), 0), min(int(np.ceil(cv + r_px + 2)), H - 1)
        uu, vv = np.meshgrid(np.arange(u0, u1 + 1), np.arange(v0, v1 + 1))
        d = np.hypot(uu - cu, vv - cv)
        cov = _disc_coverage(d, r_px)
        if not c.filled:
            cov = cov - _disc_coverage(d, c.r_inner * ppm)
        ink[v0:v1 + 1, u0:u1 + 1] += cov.astype(np.float32)
    return np.clip(ink, 0.0, 1.0, out=ink)


def landmark_image(landmark_id: int, dpi: float = 300) -> np.ndarray:
    """The landmark sheet rasterised at ``dpi``: (H, W) uint8, 255 paper, 0 ink.

    At 300 dpi the image is 3508 x 4961 pixels (A3 portrait).  Pixel (u, v) has its centre
    at sheet ``((u + 0.5), (v + 0.5)) * 25.4 / dpi`` mm.
    """
    ink = ink_coverage(landmark_id, dpi)
    img = np.rint(255.0 * (1.0 - ink)).astype(np.uint8)
    import cv2                                        # anti-aliased lines for the print marks

    ppm = dpi / MM_PER_INCH
    shift = 4
    width = max(1, int(round(MARK_STROKE_MM * ppm)))
    for x0, y0, x1, y1 in print_marks(landmark_id):
        p0 = tuple(int(round((v * ppm - 0.5) * 2 ** shift)) for v in (x0, y0))
        p1 = tuple(int(round((v * ppm - 0.5) * 2 ** shift)) for v in (x1, y1))
        cv2.line(img, p0, p1, 0, width, cv2.LINE_AA, shift)
    return img


# --------------------------------------------------------------------------- PNG
def _png_chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


def encode_png(gray: np.ndarray, dpi: float | None = None) -> bytes:
    """An 8-bit grayscale PNG of ``gray`` (H, W) uint8, with a pHYs chunk when ``dpi`` is
    given so that it prints at true size."""
    gray = np.ascontiguousarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(f"gray: expected a 2-D uint8 array, got {gray.dtype} of shape {gray.shape}")
    h, w = gray.shape
    raw = np.empty((h, w + 1), np.uint8)
    raw[:, 0] = 0                                # filter type None on every scanline
    raw[:, 1:] = gray
    out = [b"\x89PNG\r\n\x1a\n", _png_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))]
    if dpi is not None:
        ppmeter = int(round(dpi / 0.0254))
        out.append(_png_chunk(b"pHYs", struct.pack(">IIB", ppmeter, ppmeter, 1)))
    out.append(_png_chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)))
    out.append(_png_chunk(b"IEND", b""))
    return b"".join(out)


def write_landmark_png(landmark_id: int, path, dpi: float = 300) -> Path:
    """Write the landmark raster (:func:`landmark_image`) as a PNG that prints at true size."""
    return write_bytes(path, encode_png(landmark_image(landmark_id, dpi), dpi))


# --------------------------------------------------------------------------- PDF
_KAPPA = 4.0 * (np.sqrt(2.0) - 1.0) / 3.0     # Bezier handle length of a quarter circle


def _circle_path(cx: float, cy: float, r: float) -> str:
    """A closed circle as 4 cubic Bezier arcs (PDF path operators, current user units)."""
    k = _KAPPA * r
    f = lambda v: f"{v:.4f}"  # noqa: E731
    return "\n".join([
        f"{f(cx + r)} {f(cy)} m",
        f"{f(cx + r)} {f(cy + k)} {f(cx + k)} {f(cy + r)} {f(cx)} {f(cy + r)} c",
        f"{f(cx - k)} {f(cy + r)} {f(cx - r)} {f(cy + k)} {f(cx - r)} {f(cy)} c",
        f"{f(cx - r)} {f(cy - k)} {f(cx - k)} {f(cy - r)} {f(cx)} {f(cy - r)} c",
        f"{f(cx + k)} {f(cy - r)} {f(cx + r)} {f(cy - k)} {f(cx + r)} {f(cy)} c",
        "h",
    ])


def page_content(art: SheetDesign) -> str:
    """The PDF content stream of one sheet: drawn in sheet mm with y down via one ``cm``."""
    h_pt = SHEET_MM[1] * PT_PER_MM
    ops = ["q", f"{PT_PER_MM:.9f} 0 0 {-PT_PER_MM:.9f} 0 {h_pt:.6f} cm", "0 g"]
    for x, y, w, h in art.black_squares:
        ops.append(f"{x:.4f} {y:.4f} {w:.4f} {h:.4f} re")
    ops.append("f")
    for c in art.circles:
        ops.append(_circle_path(c.cx, c.cy, c.r_outer))
        if c.filled:
            ops.append("f")
        else:                                    # ring: outer and inner circle, even-odd fill
            ops.append(_circle_path(c.cx, c.cy, c.r_inner))
            ops.append("f*")
    ops.append(f"{MARK_STROKE_MM:.3f} w 1 J 0 G")      # print marks: id digits and scale bar, stroked
    for x0, y0, x1, y1 in print_marks(art.landmark_id):
        ops.append(f"{x0:.4f} {y0:.4f} m {x1:.4f} {y1:.4f} l")
    ops.append("S")
    ops.append("Q")
    return "\n".join(ops) + "\n"


def landmark_pdf(landmark_id: int) -> bytes:
    """A one-page vector PDF of the landmark, A3 portrait at true scale
    (MediaBox 841.89 x 1190.55 pt)."""
    art = design(landmark_id)
    content = page_content(art).encode("ascii")
    w_pt, h_pt = SHEET_MM[0] * PT_PER_MM, SHEET_MM[1] * PT_PER_MM
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {w_pt:.2f} {h_pt:.2f}] "
         f"/Resources << >> /Contents 4 0 R >>").encode("ascii"),
        b"<< /Length " + str(len(content)).encode("ascii") + b" >>\nstream\n" + content + b"endstream",
        (f"<< /Title (fgloc landmark {art.landmark_id}) /Creator (fgloc) "
         f"/Subject (A3 portrait at 100% scale: 70 mm squares) >>").encode("ascii"),
    ]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode("ascii") + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n".encode("ascii")
    out += b"0000000000 65535 f \n"
    for off in offsets:
        out += f"{off:010d} 00000 n \n".encode("ascii")
    out += (f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R /Info 5 0 R >>\n"
            f"startxref\n{xref}\n%%EOF\n").encode("ascii")
    return bytes(out)


def write_landmark_pdf(landmark_id: int, path) -> Path:
    """Write :func:`landmark_pdf` atomically to ``path``."""
    return write_bytes(path, landmark_pdf(landmark_id))


# --------------------------------------------------------------------------- printing
def parse_ids(text: str) -> list[int]:
    """``"0-14"``, ``"3"``, ``"0,2,5-7"`` -> sorted unique ids; ValueError naming the part."""
    ids: set[int] = set()
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part:
                lo, hi = (int(v) for v in part.split("-", 1))
                if lo > hi:
                    raise ValueError
                ids.update(range(lo, hi + 1))
            else:
                ids.add(int(part))
        except ValueError:
            raise ValueError(f"expected ids like 0-14 or 0,2,5-7; cannot read {part!r}") from None
    bad = sorted(i for i in ids if not 0 <= i < 2 ** ID_BITS)
    if bad:
        raise ValueError(f"id {bad[0]} is outside 0..{2 ** ID_BITS - 1} ({ID_BITS} id bits)")
    if not ids:
        raise ValueError(f"no ids in {text!r}")
    return sorted(ids)


def write_landmark_sheets(ids, out_dir, dpi: float = 300, progress: bool = True) -> list[Path]:
    """Write ``landmark_NN.pdf`` (vector, A3 at true scale) and ``landmark_NN.png`` (``dpi``,
    with pHYs) for every id into ``out_dir``; returns the paths written."""
    from tqdm import tqdm

    out_dir = Path(out_dir)
    paths = []
    for i in tqdm(list(ids), desc="landmarks", unit="sheet", disable=None if progress else True):
        paths.append(write_landmark_pdf(i, out_dir / f"landmark_{int(i):02d}.pdf"))
        paths.append(write_landmark_png(i, out_dir / f"landmark_{int(i):02d}.png", dpi))
    return paths
