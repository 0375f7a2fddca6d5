"""Printable landmark artwork: geometry, raster, PNG and PDF against the spec's numbers
(flight-format spec section 3), measured independently on the raster and in the PDF."""
from __future__ import annotations

import re
import struct
import zlib

import cv2
import numpy as np
import pytest

from fgloc.cli import main as cli_main
from fgloc.vision import artwork

DPI = 300
PPM = DPI / 25.4                         # pixels per mm
# spec section 3, typed in by hand
BOARD_X = [8.5 + 70 * i for i in range(5)]      # 8.5 ... 288.5 mm
BOARD_Y = [10 + 70 * j for j in range(6)]       # 10 ... 360 mm
CIRCLE_X = [43.5, 113.5, 183.5, 253.5]
CIRCLE_Y = 390.0


@pytest.fixture(scope="module")
def raster11():
    return artwork.landmark_image(11, DPI)


def test_geometry_matches_spec_numbers():
    corners = artwork.inner_corners_mm()
    assert corners.shape == (12, 2)
    np.testing.assert_allclose(corners[0], [78.5, 290.0])       # bottom-left inner corner
    np.testing.assert_allclose(corners[2], [218.5, 290.0])
    np.testing.assert_allclose(corners[3], [78.5, 220.0])       # k = 3 r + c: r up the sheet
    np.testing.assert_allclose(corners[11], [218.5, 80.0])
    np.testing.assert_allclose(artwork.circle_centres_mm(), [[x, CIRCLE_Y] for x in CIRCLE_X])
    own = artwork.sheet_to_own(corners)
    r, c = np.divmod(np.arange(12), 3)
    np.testing.assert_allclose(own, np.c_[c * 0.07, r * 0.07], atol=1e-12)
    np.testing.assert_allclose(artwork.own_to_sheet(own), corners, atol=1e-9)
    # the sheet outline in own axes: corner 0 is 78.5 mm from the left, 130 mm above the bottom
    np.testing.assert_allclose(artwork.sheet_outline_own(),
                               [[-0.0785, 0.29], [0.2185, 0.29], [0.2185, -0.13], [-0.0785, -0.13]], atol=1e-12)
    d = artwork.design(0)
    assert len(d.black_squares) == 10
    assert all(not c.filled and c.r_outer == 20.0 and c.r_inner == 16.0 for c in d.circles)
    assert all(c.filled for c in artwork.design(15).circles)


def test_raster_size_and_square_colours(raster11):
    assert raster11.shape == (4961, 3508) and raster11.dtype == np.uint8     # A3 at 300 dpi
    for j in range(5):
        for i in range(4):
            u = round((8.5 + 70 * i + 35) * PPM - 0.5)
            v = round((10 + 70 * j + 35) * PPM - 0.5)
            assert raster11[v, u] == (0 if (i + j) % 2 == 0 else 255), (i, j)  # top-left black
    # margins are paper
    assert raster11[: int(9.5 * PPM)].min() == 255
    assert raster11[:, : int(8 * PPM)].min() == 255


def _edge_positions(profile_ink: np.ndarray) -> list[float]:
    """Positions (mm, from the start of the profile) of every black/white edge of a 1-D
    ink profile, from the area under it between edges (exact for box-filtered edges)."""
    ink = profile_ink.astype(float)
    state = ink > 0.5
    flips = np.flatnonzero(state[1:] != state[:-1])
    edges = []
    for f in flips:
        lo, hi = max(f - 3, 0), min(f + 5, len(ink))
        seg = ink[lo:hi]
        if state[f]:                      # black -> white: black length from lo
            edges.append((lo + seg.sum()) / PPM)
        else:                             # white -> black
            edges.append((hi - seg.sum()) / PPM)
    return edges


def test_square_edges_at_exact_subpixel_positions(raster11):
    ink = 1.0 - raster11 / 255.0
    # rows through board rows 0 and 1 (y = 45, 115 mm): row 0 starts black, row 1 ends black
    np.testing.assert_allclose(_edge_positions(ink[round(45 * PPM - 0.5)]), BOARD_X[:4], atol=0.005)
    np.testing.assert_allclose(_edge_positions(ink[round(115 * PPM - 0.5)]), BOARD_X[1:], atol=0.005)
    # a column through board column 0 (x = 43.5 mm): square edges, then the ID circle's edges
    col = ink[:, round(43.5 * PPM - 0.5)]
    edges = _edge_positions(col)
    np.testing.assert_allclose(edges[:6], BOARD_Y, atol=0.005)
    np.testing.assert_allclose(edges[6:], [CIRCLE_Y - 20, CIRCLE_Y + 20], atol=0.05)   # filled bit 0


@pytest.mark.parametrize("landmark_id", range(16))
def test_circle_fill_encodes_the_id(landmark_id):
    dpi = 40
    img = artwork.landmark_image(landmark_id, dpi)
    ppm = dpi / 25.4
    bits = []
    for b, x in enumerate(CIRCLE_X):
        centre = img[round(CIRCLE_Y * ppm - 0.5), round(x * ppm - 0.5)]
        ring = img[round(CIRCLE_Y * ppm - 0.5), round((x + 18.0) * ppm - 0.5)]    # inside the 4 mm outline
        assert ring < 60, "every circle has a black rim"
        bits.append(centre < 128)
    assert artwork.id_from_bits(bits) == landmark_id
    assert sum(bit << b for b, bit in enumerate(bits)) == landmark_id   # bit b under column b (eq. 5.1)


def test_circle_areas(raster11):
    ink = 1.0 - raster11 / 255.0
    for b, x in enumerate(CIRCLE_X):
        u0, u1 = int((x - 23) * PPM), int((x + 23) * PPM)
        v0, v1 = int((CIRCLE_Y - 23) * PPM), int((CIRCLE_Y + 23) * PPM)
        area = ink[v0:v1, u0:u1].sum() / PPM ** 2
        expected = np.pi * 20 ** 2 if (11 >> b) & 1 else np.pi * (20 ** 2 - 16 ** 2)
        assert area == pytest.approx(expected, rel=2e-3)


def test_opencv_finds_the_board_with_corner0_where_the_spec_says():
    dpi = 60
    img = artwork.landmark_image(5, dpi)
    blurred = cv2.GaussianBlur(img, (0, 0), 1.0)   # cornerSubPix wants a smooth saddle
    ok, found = cv2.findChessboardCorners(blurred, (3, 4))
    assert ok
    found = cv2.cornerSubPix(blurred, found, (5, 5), (-1, -1),
                             (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)).reshape(-1, 2)
    expected = artwork.inner_corners_mm() * dpi / 25.4 - 0.5
    d = np.linalg.norm(found[:, None] - expected[None], axis=2)
    assert d.min(axis=1).max() < 0.06                  # the same 12 points, sub-pixel
    # corner 0: the inner corner nearest the ID row (largest y), on the left (smallest x)
    c0 = expected[0]
    assert c0[1] == expected[:, 1].max() and c0[0] == expected[:, 0].min()
    # its four quadrants: black below-left and above-right (diagonals of a chessboard corner)
    v, u = int(round(c0[1])), int(round(c0[0]))
    assert img[v + 5, u - 5] == 0 and img[v - 5, u + 5] == 0
    assert img[v - 5, u - 5] == 255 and img[v + 5, u + 5] == 255


def test_own_to_pixel_matrix_matches_raster_convention():
    A = artwork.own_to_pixel_matrix(DPI)
    own = artwork.sheet_to_own(artwork.inner_corners_mm())
    px = np.c_[own, np.ones(12)] @ A.T
    np.testing.assert_allclose(px[:, :2], artwork.inner_corners_mm() * PPM - 0.5, atol=1e-9)


def _png_chunks(data: bytes):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, {}
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        crc = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        assert crc == zlib.crc32(tag + body) & 0xFFFFFFFF
        chunks.setdefault(tag, []).append(body)
        pos += 12 + n
    return chunks


def test_png_is_decodable_and_prints_at_true_scale(tmp_path):
    path = artwork.write_landmark_png(6, tmp_path / "lm6.png", dpi=50)
    data = path.read_bytes()
    chunks = _png_chunks(data)
    ppx, ppy, unit = struct.unpack(">IIB", chunks[b"pHYs"][0])
    assert unit == 1 and ppx == ppy == round(50 / 0.0254)
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(decoded, artwork.landmark_image(6, 50))


def test_pdf_is_well_formed_a3_at_true_scale():
    pdf = artwork.landmark_pdf(13)
    assert pdf.startswith(b"%PDF-1.")
    assert pdf.rstrip().endswith(b"%%EOF")
    # startxref points at the xref table; every xref offset points at its object
    startxref = int(re.search(rb"startxref\s+(\d+)\s+%%EOF", pdf).group(1))
    assert pdf[startxref:startxref + 4] == b"xref"
    m = re.match(rb"xref\s+0 (\d+)\s+", pdf[startxref:])
    n = int(m.group(1))
    entries = re.findall(rb"(\d{10}) (\d{5}) ([nf]) ?\r?\n", pdf[startxref:])
    assert len(entries) == n
    for i, (off, _gen, kind) in enumerate(entries[1:], start=1):
        assert kind == b"n"
        assert pdf[int(off):].startswith(f"{i} 0 obj".encode())
    trailer = pdf[pdf.rindex(b"trailer"):]
    assert f"/Size {n}".encode() in trailer and b"/Root 1 0 R" in trailer
    assert b"/MediaBox [0 0 841.89 1190.55]" in pdf                 # A3 portrait in points
    # the content stream: /Length matches, the cm maps sheet mm (y down) to points (y up)
    sm = re.search(rb"<< /Length (\d+) >>\nstream\n", pdf)
    length = int(sm.group(1))
    content = pdf[sm.end():sm.end() + length].decode()
    assert pdf[sm.end() + length:].startswith(b"endstream")
    a, b, c, d, e, f = (float(v) for v in re.search(r"^(\S+) (\S+) (\S+) (\S+) (\S+) (\S+) cm$", content, re.M).groups())
    to_pt = lambda x, y: (a * x + c * y + e, b * x + d * y + f)  # noqa: E731
    np.testing.assert_allclose(to_pt(0, 0), (0, 1190.55), atol=0.01)
    np.testing.assert_allclose(to_pt(297, 420), (841.89, 0), atol=0.01)
    rects = sorted(tuple(float(v) for v in r) for r in re.findall(r"^(\S+) (\S+) (\S+) (\S+) re$", content, re.M))
    expected = sorted((8.5 + 70 * i, 10 + 70 * j, 70.0, 70.0) for j in range(5) for i in range(4) if (i + j) % 2 == 0)
    np.testing.assert_allclose(rects, expected)
    # circles: closed paths of 4 cubic Bezier arcs, within 0.03 mm of a true circle of
    # radius 20 (outer) or 16 mm (inner hole of a 0-bit), centred on the spec's ID row
    paths, current = [], None
    for line in content.splitlines():
        tok = line.split()
        if tok and tok[-1] == "m":
            current = [np.array([float(tok[0]), float(tok[1])])]
            paths.append(current)
        elif tok and tok[-1] == "c":
            current.append(np.array([float(v) for v in tok[:6]]).reshape(3, 2))
    assert len(paths) == 4 + (4 - bin(13).count("1"))
    t = np.linspace(0, 1, 21)[:, None]
    for p0, *arcs in paths:
        assert len(arcs) == 4
        centre = np.mean([arc[2] for arc in arcs], axis=0)
        prev, radii = p0, []
        for arc in arcs:
            q = (1 - t) ** 3 * prev + 3 * (1 - t) ** 2 * t * arc[0] + 3 * (1 - t) * t ** 2 * arc[1] + t ** 3 * arc[2]
            radii.append(np.hypot(*(q - centre).T))
            prev = arc[2]
        r = np.concatenate(radii)
        nominal = 20.0 if r.mean() > 18 else 16.0
        assert np.abs(r - nominal).max() < 0.03
        assert min(np.hypot(centre[0] - x, centre[1] - CIRCLE_Y) for x in CIRCLE_X) < 1e-6
    assert content.count("\nf*\n") == 4 - bin(13).count("1")


@pytest.mark.parametrize("landmark_id", [0, 13, 15])
def test_pdf_reads_in_an_independent_parser(landmark_id):
    """pypdf in strict mode (rejects a broken xref or trailer) sees one A3 page whose content
    stream fills 10 rectangles and one path per circle (even-odd for the 0-bit rings)."""
    import io
    from collections import Counter

    import pypdf
    reader = pypdf.PdfReader(io.BytesIO(artwork.landmark_pdf(landmark_id)), strict=True)
    assert len(reader.pages) == 1
    page = reader.pages[0]
    assert [float(v) for v in page.mediabox] == pytest.approx([0, 0, 297 / 25.4 * 72, 420 / 25.4 * 72], abs=0.01)
    ops = Counter(op for _, op in pypdf.generic.ContentStream(page.get_contents(), reader).operations)
    ones = bin(landmark_id).count("1")
    assert ops[b"re"] == 10
    marks = len(artwork.print_marks(landmark_id))
    assert ops[b"m"] == 4 + (4 - ones) + marks and ops[b"c"] == 4 * (ops[b"m"] - marks)
    assert ops[b"l"] == marks and ops[b"S"] == 1
    assert ops[b"f"] == 1 + ones and ops[b"f*"] == 4 - ones
    assert str(landmark_id) in reader.metadata.title


def test_parse_ids():
    assert artwork.parse_ids("0-3,7, 9") == [0, 1, 2, 3, 7, 9]
    for bad in ("3-1", "x", "16", ""):
        with pytest.raises(ValueError):
            artwork.parse_ids(bad)
    with pytest.raises(ValueError):
        artwork.design(16)


def test_cli_prints_sheets_and_layout(tmp_path, capsys):
    layout = tmp_path / "landmarks.yaml"
    layout.write_text("square_size: 0.07\nsquares: [4, 5]\nid_bits: 4\nlandmarks:\n"
                      "  - {id: 0, position: [0.0, 0.0, 0.0], yaw: 0.0}\n"
                      "  - {id: 3, position: [1.0, 0.5, 0.0], yaw: 0.4}\n")
    out = tmp_path / "print"
    assert cli_main(["landmarks", "print", "--out", str(out), "--layout", str(layout), "--dpi", "30"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["landmark_00.pdf", "landmark_00.png", "landmark_03.pdf", "landmark_03.png",
                     "layout.pdf", "layout.png"]
    assert cv2.imread(str(out / "layout.png")) is not None
    assert (out / "layout.pdf").read_bytes().startswith(b"%PDF")
    png = cv2.imread(str(out / "landmark_03.png"), cv2.IMREAD_GRAYSCALE)
    np.testing.assert_array_equal(png, artwork.landmark_image(3, 30))
    capsys.readouterr()
    assert cli_main(["landmarks", "print", "--ids", "0-16", "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "16" in err[0]


def test_layout_sheet_draws_each_sheet_to_scale():
    from matplotlib.patches import Polygon

    from fgloc.flight import Landmark, LandmarkMap
    from fgloc.vision.layout_sheet import layout_figure

    lms = LandmarkMap(0.07, (4, 5), 4, (Landmark(2, np.array([0.0, 1.0, 0.0]), 0.0),
                                        Landmark(5, np.array([1.0, 1.5, 0.0]), np.pi / 2)))
    fig = layout_figure(lms)
    ax = fig.axes[0]
    outlines = [p.get_xy()[:4] for p in ax.patches if isinstance(p, Polygon) and p.get_facecolor()[:3] == (1, 1, 1)
                and len(p.get_xy()) <= 5]
    assert len(outlines) == 2
    # id 2, yaw 0: 297 mm along X_L, 420 mm along Y_L, corner 0 at 78.5 mm from the left, 130 mm up
    np.testing.assert_allclose(np.ptp(outlines[0], axis=0), [0.297, 0.420], atol=1e-9)
    np.testing.assert_allclose(outlines[0].min(axis=0), [-0.0785, 1.0 - 0.130], atol=1e-9)
    # id 5, yaw 90 deg: the sheet's width now lies along Y_L
    np.testing.assert_allclose(np.ptp(outlines[1], axis=0), [0.420, 0.297], atol=1e-9)
    assert ax.get_aspect() == 1.0
    labels = [t.get_text() for t in ax.texts]
    assert any(t.startswith("id 2\n(0.00, 1.00)") for t in labels) and any(t.startswith("id 5") for t in labels)


def _read_seven_segment(ink, x0, y0, ppm):
    """Digits read back from the raster: a segment is on when its midpoint is inked."""
    w, h = artwork.DIGIT_SIZE_MM
    mids = {"a": (0.5, 0), "b": (1, 0.25), "c": (1, 0.75), "d": (0.5, 1), "e": (0, 0.75), "f": (0, 0.25), "g": (0.5, 0.5)}
    table = {"".join(sorted(v)): k for k, v in {"0": "abcdef", "1": "bc", "2": "abdeg", "3": "abcdg", "4": "bcfg",
                                                 "5": "acdfg", "6": "acdefg", "7": "abc", "8": "abcdefg",
                                                 "9": "abcdfg"}.items()}
    out = ""
    for i in range(3):
        x = x0 + i * (w + 1.5)
        on = "".join(sorted(s for s, (a, b) in mids.items()
                            if ink[round((y0 + b * h) * ppm - 0.5), round((x + a * w) * ppm - 0.5)] > 0.3))
        if not on:
            break
        out += table[on]
    return out


@pytest.mark.parametrize("landmark_id", [0, 7, 12])
def test_print_marks_id_digits_and_scale_bar(landmark_id):
    dpi = 600
    ppm = dpi / 25.4
    ink = 1.0 - artwork.landmark_image(landmark_id, dpi) / 255.0
    top = artwork.MARK_TOP_MM
    assert _read_seven_segment(ink, 8.5 + 1.0, top, ppm) == str(landmark_id)
    # the scale bar: a line along y = top + 2 mm, ink from 150 to 250 mm (ticks at both ends)
    row = ink[round((top + 2.0) * ppm - 0.5)]
    inked = np.flatnonzero(row > 0.5) / ppm
    bar = inked[(inked > 140) & (inked < 252)]
    assert bar.min() == pytest.approx(150.0, abs=0.5) and bar.max() == pytest.approx(250.0, abs=0.5)
    assert _read_seven_segment(ink, 253.0, top, ppm) == "100"
    # print marks only: the renderer's texture (the spec's design) has none
    cov = artwork.ink_coverage(landmark_id, 100)
    assert cov[int(411 * 100 / 25.4):].max() == 0.0
