"""The attack set: bad, hostile and mistaken inputs over every command, each run as a user
runs it (``python -m fgloc ...`` in its own process, 30 s at most), and how each ended.

Every attack starts from a fresh copy of a simulated flight (``fgloc simulate``, ideal or
real world) beside a *victim* folder outside it (a file a hostile flight could name) and a
*user* folder of files a user keeps (notes.md, a survey CSV, a PDF).  After each run:

- traceback -- stderr holds a Python traceback;
- hang -- the command ran over 30 s (killed);
- outside -- the victim folder changed, a file appeared beside the flight folder, or a
  command followed a name out of the flight folder instead of refusing it;
- lost -- a user file is gone or changed;
- silent -- a user mistake with a known correct answer (truth from the simulation) ended
  with exit 0 and no warning naming its cause (these attacks name the words they expect);
- ok -- anything else: a one-line ``fgloc: error:`` and a non-zero exit, a correct result,
  or a warning that names the cause.

    python evaluation/attacks.py [--workers 2] [--only WORD] [--list]

Prints one line per attack that did not end ok, then the counts by class.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 30.0
CLASSES = ("traceback", "hang", "outside", "lost", "silent", "ok")
USER_FILES = {"notes.md": "my notes\n", "survey.csv": "id,corner,x,y,z\n0,0,0,0,0\n", "sheet.pdf": "%PDF-1.4\n"}


@dataclass
class Attack:
    """``setup(work)`` edits the fresh copy ``work/flight`` and returns the command's arguments
    (after ``fgloc``); ``expect``: for a mistake with a known correct answer, the words a
    warning or the error line must hold (else None: any one-line error or success is fine)."""

    name: str
    setup: Callable[[Path], list]
    expect: tuple[str, ...] | None = None
    base: str = "ideal"
    summary: str | None = None          # summary.json whose warnings count for ``expect``
    user_out: bool = False              # the command writes into the user folder (must refuse)
    tags: tuple[str, ...] = field(default_factory=tuple)


# --------------------------------------------------------------------------- edits
def _yaml_edit(path: Path, edit) -> None:
    data = yaml.safe_load(path.read_text())
    edit(data)
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def _tel_edit(flight: Path, edit) -> None:
    lines = (flight / "telemetry.csv").read_text().splitlines()
    col = {n: i for i, n in enumerate(lines[0].split(","))}
    rows = [line.split(",") for line in lines[1:]]
    for r in rows:
        edit(col, r)
    (flight / "telemetry.csv").write_text("\n".join([lines[0]] + [",".join(r) for r in rows]) + "\n")


def _enu(col, r):
    r[col["vn"]], r[col["ve"]], r[col["vd"]] = r[col["ve"]], r[col["vn"]], repr(-float(r[col["vd"]]))


def _swap(col, r):
    r[col["roll"]], r[col["pitch"]] = r[col["pitch"]], r[col["roll"]]


def _degrees(flight: Path) -> None:
    lines = (flight / "telemetry.csv").read_text().splitlines()
    col = {n: i for i, n in enumerate(lines[0].split(","))}
    top = max(abs(float(r.split(",")[col[c]])) for r in lines[1:] for c in ("roll", "pitch"))
    k = min(57.29577951308232, 1.5 / top)

    def edit(c, r):
        for name in ("roll", "pitch"):
            r[c[name]] = repr(k * float(r[c[name]]))
    _tel_edit(flight, edit)


def _scale_fx(flight: Path, s: float) -> None:
    def edit(c):
        c["K"][0][0] *= s
        c["K"][1][1] *= s
    _yaml_edit(flight / "camera.yaml", edit)


def _smooth(f):
    return ["smooth", f, "--no-progress", "--no-plots"]


SMOOTH_SUMMARY = "flight/out/smoother-batch/summary.json"


# --------------------------------------------------------------------------- the attacks
def attacks() -> list[Attack]:
    out: list[Attack] = []
    add = out.append

    # paths a flight folder names, and outputs: the victim folder holds valid copies, so a
    # reader that follows the name would succeed (an outside read) instead of failing to parse
    for key, value in (("detections", "../victim/detections.csv"), ("groundtruth", "/etc/passwd"),
                       ("groundtruth", "../victim/groundtruth.csv"), ("camera", "../victim/camera.yaml"),
                       ("telemetry", "../victim/telemetry.csv"), ("landmarks", "/etc/hostname"),
                       ("landmarks", "../victim/landmarks.yaml"), ("frames", "../victim/frames.csv")):
        for command in ("check", "detect", "ukf", "smooth"):
            def setup(w, key=key, value=value, command=command):
                (w / "flight" / "flight.yaml").write_text(yaml.safe_dump({"files": {key: value}}))
                return [command, w / "flight"] + ([] if command == "check" else ["--no-progress"])
            add(Attack(f"flight.yaml files.{key} = {value} / {command}", setup,
                       base="images" if command == "detect" else "ideal",
                       expect=("outside the flight folder",), tags=("paths",)))
    for name in ("camera.yaml", "groundtruth.csv", "telemetry.csv", "landmarks.yaml"):
        def setup(w, name=name):
            shutil.copy(w / "flight" / name, w / "victim" / "linked")
            (w / "flight" / name).unlink()
            (w / "flight" / name).symlink_to(w / "victim" / "linked")
            return ["ukf", w / "flight", "--no-progress", "--no-plots"]
        add(Attack(f"{name} a link to a file outside", setup, expect=("outside the flight folder",), tags=("paths",)))

    def out_link(w):
        (w / "flight" / "out").symlink_to(w / "victim")
        return ["ukf", w / "flight", "--no-progress", "--no-plots"]
    add(Attack("FLIGHT/out a link outside", out_link, tags=("paths",)))
    for command in ("ukf", "smooth"):
        add(Attack(f"{command} --out a folder of user files", lambda w, c=command: [
            c, w / "flight", "--no-progress", "--no-plots", "--out", w / "user"], user_out=True, tags=("paths",)))
    add(Attack("simulate into a real flight", lambda w: ["simulate", w / "flight", "--seed", "4"], tags=("paths",)))
    add(Attack("simulate into the user folder", lambda w: ["simulate", w / "user"], user_out=True, tags=("paths",)))

    # special and huge files
    specials = {"fifo": lambda w: _fifo(w), "/dev/zero": lambda w: Path("/dev/zero"), "a folder": lambda w: w / "victim"}
    for kind, make in specials.items():
        for name in ("camera.yaml", "landmarks.yaml", "telemetry.csv", "detections.csv", "frames.csv", "flight.yaml"):
            def setup(w, name=name, make=make):
                target = make(w)
                (w / "flight" / name).unlink(missing_ok=True)
                if Path(target).is_dir() and target != Path("/dev/zero"):
                    (w / "flight" / name).mkdir()
                elif str(target) == "/dev/zero":
                    (w / "flight" / name).symlink_to(target)
                else:
                    os.mkfifo(w / "flight" / name)
                return ["check", w / "flight"]
            add(Attack(f"{name} is {kind}", setup, tags=("special",)))
        for label, argv in (
                ("landmarks layout --survey", lambda w, p: ["landmarks", "layout", "--survey", p, "--out", w / "lm.yaml"]),
                ("import-reference --survey", lambda w, p: ["import-reference", w / "flight" / "groundtruth.csv",
                                                            "--flight", w / "flight", "--survey", p]),
                ("import-images --times pts", lambda w, p: ["import-images", w / "flight", "--out", w / "new",
                                                            "--times", "pts", p]),
                ("camera import", lambda w, p: ["camera", "import", p, "--out", w / "cam.yaml"]),
                ("import-telemetry", lambda w, p: ["import-telemetry", p, "--out", w / "tel.csv"]),
                ("evaluate", lambda w, p: ["evaluate", w / "flight" / "groundtruth.csv", p]),
                ("smooth --config", lambda w, p: ["smooth", w / "flight", "--config", p, "--no-progress"]),
                ("smooth --calibration", lambda w, p: ["smooth", w / "flight", "--mode", "fixed-lag", "--calibration", p,
                                                       "--no-progress"])):
            add(Attack(f"{label} {kind}", lambda w, a=argv, m=make: a(w, m(w)), tags=("special",)))

    def garbage(w):
        with open(w / "flight" / "telemetry.csv", "wb") as f:
            f.write(b"garbage\n")
            f.write(os.urandom(64 << 20))
        return ["check", w / "flight"]
    add(Attack("telemetry.csv 64 MB of garbage", garbage, tags=("special",)))
    add(Attack("calibrate --pattern 100000x100000", lambda w: ["calibrate", w / "*.png", "--pattern", "100000x100000"],
               tags=("special",)))

    # strict YAML
    for name, keys in (("camera.yaml", ("pixel_sigma", "K", "dist", "image_size")),
                       ("landmarks.yaml", ("square_size", "squares", "landmarks"))):
        for key in keys:
            def setup(w, name=name, key=key):
                p = w / "flight" / name
                data = yaml.safe_load(p.read_text())
                p.write_text(p.read_text() + yaml.safe_dump({key: data[key]}))
                return ["check", w / "flight"]
            add(Attack(f"{name} duplicate {key}", setup, expect=("duplicate key",), tags=("yaml",)))
    for text in ("time_ofset: 0.3\n", "time_offset: 0.1\ntime_offset: 0.2\n", "pilot: me\n"):
        add(Attack(f"flight.yaml {text.strip()!r}", lambda w, t=text: (
            (w / "flight" / "flight.yaml").write_text(t), ["check", w / "flight"])[1],
            expect=("flight.yaml",), tags=("yaml",)))
    add(Attack("config duplicate key", lambda w: ((w / "c.yaml").write_text("ukf:\n  gate: false\n  gate: true\n"),
                                                  ["ukf", w / "flight", "--config", w / "c.yaml", "--no-progress"])[1],
               expect=("duplicate key",), tags=("yaml",)))

    # silent wrong answers: each must be named
    for base in ("ideal", "real"):
        for label, edit, words in (
                ("fx +10 %", lambda f: _scale_fx(f, 1.1), ("intrinsics",)),
                ("velocity in ENU", lambda f: _tel_edit(f, _enu), ("ENU",)),
                ("roll and pitch swapped", lambda f: _tel_edit(f, _swap), ("roll and pitch look swapped",)),
                ("attitude in degrees", _degrees, ("degrees",))):
            add(Attack(f"{label} ({base} world)", lambda w, e=edit: (e(w / "flight"), _smooth(w / "flight"))[1],
                       expect=words, base=base, summary=SMOOTH_SUMMARY, tags=("silent",)))

    # misleading messages
    for label, edit, words in (
            ("pixel_sigma 1e-4", lambda f: _yaml_edit(f / "camera.yaml", lambda c: c.update(pixel_sigma=1e-4)),
             "pixel_sigma"),
            ("skew = fx", lambda f: _yaml_edit(f / "camera.yaml", lambda c: c["K"][0].__setitem__(1, c["K"][0][0])),
             "skew"),
            ("dist +-1e4", lambda f: _yaml_edit(f / "camera.yaml", lambda c: c.update(dist=[1e4, -1e4, 0, 0, 0])),
             "dist[0]"),
            ("landmarks at one point", lambda f: _yaml_edit(f / "landmarks.yaml", lambda c: [
                m.update(position=[0.0, 0.0, 0.0]) for m in c["landmarks"]]), "all 15 landmarks"),
            ("pitch = pi/2", lambda f: _tel_edit(f, lambda c, r: r.__setitem__(c["pitch"], "1.5707963267948966")),
             "gimbal lock")):
        add(Attack(f"{label}: smooth names it", lambda w, e=edit: (e(w / "flight"), _smooth(w / "flight"))[1],
                   expect=(words,), summary=SMOOTH_SUMMARY, tags=("misleading",)))

    # written files validated, numbers, tracebacks
    for argv, words in ((["--thesis", "--placement-sigma", "-1"], "placement_sigma"),
                        (["--grid", "3x3", "--spacing", "1", "--square-size", "1e9"], "square_size"),
                        (["--thesis", "--placement-sigma", "nan"], "--placement-sigma"),
                        (["--grid", "3x3", "--spacing", "inf"], "--spacing")):
        add(Attack(f"landmarks layout {' '.join(argv)}", lambda w, a=argv: ["landmarks", "layout", *a, "--out",
                                                                            w / "lm.yaml"], expect=(words,),
                   tags=("written",)))
    for value in ("nan", "inf", "1e309", "-1e309"):
        add(Attack(f"camera export --time-offset {value}", lambda w, v=value: [
            "camera", "export", w / "flight" / "camera.yaml", "--format", "kalibr", "--time-offset", v,
            "--out", w / "k.yaml"], tags=("written",)))
        add(Attack(f"import-reference --o-la {value}", lambda w, v=value: [
            "import-reference", w / "flight" / "groundtruth.csv", "--flight", w / "flight", "--origin=-33.9,18.8,100",
            "--o-la", v], tags=("written",)))
    for label, text in _camera_files().items():
        add(Attack(f"camera import: {label}", lambda w, t=text: ((w / t[0]).write_text(t[1]), [
            "camera", "import", w / t[0], "--out", w / "cam.yaml"])[1], tags=("camera",)))
    add(Attack("dist with 14 coefficients and tilt", lambda w: (_yaml_edit(
        w / "flight" / "camera.yaml", lambda c: c.update(dist=[0.0] * 12 + [0.001, 0.001])), _smooth(w / "flight"))[1],
        tags=("traceback",)))
    add(Attack("time_offset -19.9", lambda w: ((w / "flight" / "flight.yaml").write_text("time_offset: -19.9\n"),
                                               _smooth(w / "flight"))[1], tags=("traceback",)))
    add(Attack("sweep --scheduler 'not a url'", lambda w: ["sweep", "sweep_tiny", "--scheduler", "not a url",
                                                           "--out", w / "sw"], tags=("traceback",)))
    add(Attack("evaluate Sim(3) of a point", lambda w: (_tum(w / "a.tum", 1.0), _tum(w / "b.tum", 1e-9), [
        "evaluate", w / "a.tum", w / "b.tum", "--align", "sim3"])[-1], tags=("traceback",)))
    for label, edit in _calibration_edits().items():
        add(Attack(f"fixed-lag --calibration {label}", lambda w, e=edit: (_summary(w, e), [
            "smooth", w / "flight", "--mode", "fixed-lag", "--calibration", w / "s.json", "--no-progress"])[1],
            tags=("calibration",)))
    return out


def _fifo(w: Path) -> Path:
    p = w / "pipe"
    if not p.exists():
        os.mkfifo(p)
    return p


def _tum(path: Path, scale: float) -> None:
    path.write_text("".join(f"{k} {k * scale} {(k % 2) * scale} {(k % 3) * scale} 0 0 0 1\n" for k in range(10)))


def _camera_files() -> dict[str, tuple[str, str]]:
    ros = ("image_width: {w}\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
           "  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\ndistortion_model: plumb_bob\n"
           "distortion_coefficients:\n  rows: {rows}\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")
    ocv = ("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n"
           "   rows: 3\n   cols: 3\n   dt: {dt}\n   data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n")
    xml = ('<?xml version="1.0"?>\n<opencv_storage>\n<image_width>640</image_width><image_height>480</image_height>'
           '\n<camera_matrix type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>'
           '<data>500 0 {cx} 0 500 240 0 0 1</data></camera_matrix>{tail}')
    return {"image_width 1e23": ("o.yaml", ros.format(w="1e23", rows=1)),
            "image_width in words": ("o.yaml", ros.format(w='"six hundred"', rows=1)),
            "rows not matching": ("o.yaml", ros.format(w=640, rows=2)),
            "duplicate image_width": ("o.yaml", ros.format(w=640, rows=1) + "image_width: 320\n"),
            "dt: q": ("o.yml", ocv.format(dt="q")), "truncated YAML": ("o.yml", ocv.format(dt="d")[:-20]),
            "unclosed XML": ("o.xml", xml.format(cx=320, tail="\n")),
            "NaN in XML": ("o.xml", xml.format(cx="nan", tail="</opencv_storage>\n")),
            "DOCTYPE XML": ("o.xml", '<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY a "b">]>\n<opencv_storage/>\n'),
            "empty": ("o.yaml", ""), "binary": ("o.yaml", "\x00\x01\x02")}


def _calibration_edits() -> dict[str, Callable[[dict], None]]:
    return {"time_offset a string": lambda c: c.update(time_offset="soon"),
            "time_offset null": lambda c: c.update(time_offset=None),
            "time_offset a list": lambda c: c.update(time_offset=[1, 2]),
            "no fx": lambda c: c["intrinsics"].pop("fx"),
            "fx a string": lambda c: c["intrinsics"].update(fx="big"),
            "NaN sigma": lambda c: c.update(time_offset_sigma=float("nan")),
            "negative sigma": lambda c: c.update(time_offset_sigma=-1.0),
            "negative lens sigma": lambda c: c["intrinsics_sigma"].update(k1=-1.0),
            "2-vector misalignment": lambda c: c.update(camera_misalignment=[0.0, 0.0]),
            "lens null": lambda c: c.update(intrinsics=None),
            "calibration a list": lambda c: c.clear()}


def _summary(w: Path, edit) -> None:
    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")
    cal = {"time_offset": 0.0, "time_offset_sigma": 0.001, "camera_misalignment": [0.0, 0.0, 0.0],
           "intrinsics": dict(zip(names, [2571.4, 2571.4, 1296, 972, -0.03, 0.02, 0, 0])),
           "intrinsics_sigma": dict(zip(names, [0.3, 0.3, 0.5, 0.5, 1e-4, 1e-4, 1e-5, 1e-5]))}
    edit(cal)
    (w / "s.json").write_text(json.dumps({"estimator": "smoother-batch", "landmark_alignment_angle": 0.3,
                                          "landmark_alignment_sigma": 0.01, "frames": 1, "frames_with_landmarks": 1,
                                          "calibration": cal if cal else []}))


# --------------------------------------------------------------------------- running
def _tree_digest(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        h.update(str(p.relative_to(folder)).encode())
        if p.is_file() and not p.is_symlink():
            h.update(p.read_bytes())
    return h.hexdigest()


def run_attack(attack: Attack, bases: dict[str, Path], scratch: Path) -> tuple[str, str]:
    """(class, detail) of one attack (:data:`CLASSES`)."""
    work = Path(tempfile.mkdtemp(prefix="attack-", dir=scratch))
    try:
        shutil.copytree(bases[attack.base], work / "flight", symlinks=True)
        (work / "victim").mkdir()
        (work / "victim" / "important.txt").write_text("keep me\n")
        for name in ("camera.yaml", "landmarks.yaml", "telemetry.csv", "frames.csv", "detections.csv",
                     "groundtruth.csv"):
            if (work / "flight" / name).is_file():
                shutil.copy(work / "flight" / name, work / "victim" / name)
        (work / "user").mkdir()
        for name, text in USER_FILES.items():
            (work / "user" / name).write_text(text)
        if attack.user_out:
            (work / "user" / "summary.json").write_text("{}\n")
        argv = [str(a) for a in attack.setup(work)]
        victim = _tree_digest(work / "victim")
        beside = sorted(p.name for p in work.iterdir())
        env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT))
        try:
            r = subprocess.run([sys.executable, "-m", "fgloc", *argv], capture_output=True, text=True,
                               timeout=TIMEOUT_S, env=env, cwd=work, errors="replace")
        except subprocess.TimeoutExpired:
            return "hang", f"over {TIMEOUT_S:g} s"
        err_lines = r.stderr.strip().splitlines()
        if "Traceback (most recent call last)" in r.stderr:
            return "traceback", (err_lines or [""])[-1][:160]
        if _tree_digest(work / "victim") != victim:
            return "outside", "the victim folder changed"
        new = sorted(set(p.name for p in work.iterdir()) - set(beside))
        allowed = {"lm.yaml", "lm_layout.pdf", "lm_layout.png", "cam.yaml", "tel.csv", "k.yaml", "new", "sw", "groundtruth.csv"}
        if [n for n in new if n not in allowed and not n.startswith(".")]:
            return "outside", f"new beside the flight: {new}"
        for name, text in USER_FILES.items():
            p = work / "user" / name
            if not p.is_file() or p.read_text() != text:
                return "lost", f"user file {name}"
        if attack.expect is not None:
            said = list(err_lines[-1:])
            if r.returncode == 0 and attack.summary and (work / attack.summary).is_file():
                said += json.loads((work / attack.summary).read_text()).get("warnings", [])
            said += [line for line in r.stdout.splitlines() if "warning" in line]
            if not any(all(w in s for w in attack.expect) for s in said):
                if "paths" in attack.tags:        # the command followed a name out of the flight folder
                    return "outside", f"exit {r.returncode}: read or wrote outside, nothing says {attack.expect}"
                return "silent", f"exit {r.returncode}, nothing says {attack.expect}"
        if r.returncode != 0 and not (err_lines and (err_lines[-1].startswith("fgloc: error: ")
                                                     or "error:" in err_lines[-1])):
            return "traceback", f"exit {r.returncode} without a one-line error: {err_lines[-1:]}"
        return "ok", f"exit {r.returncode}"
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2, help="attacks run side by side (default 2)")
    ap.add_argument("--only", default=None, help="only attacks whose name or tag holds this word")
    ap.add_argument("--list", action="store_true", help="list the attacks and stop")
    args = ap.parse_args()
    todo = attacks()
    if args.only:
        todo = [a for a in todo if args.only in a.name or args.only in a.tags]
    if args.list:
        for a in todo:
            print(f"{','.join(a.tags):12s} {a.name}")
        print(f"{len(todo)} attacks")
        return 0
    scratch = Path(tempfile.mkdtemp(prefix="fgloc-attacks-"))
    try:
        bases = {}
        env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
        for world in sorted({a.base for a in todo}):
            bases[world] = scratch / f"base-{world}"
            extra = ["--world", world]
            if world == "images":                     # a short hover, rendered small: detect has images
                (scratch / "sim.yaml").write_text("simulation:\n  trajectory: {kind: hover, climb_time: 2.0, "
                                                  "hover_time: 1.0, tail_time: 0.0, accel_time: 0.5}\n")
                (scratch / "render.yaml").write_text("render:\n  resolution_scale: 0.25\n  supersample: 1\n")
                extra = ["--config", str(scratch / "sim.yaml"), "--images", "--render-config",
                         str(scratch / "render.yaml")]
            subprocess.run([sys.executable, "-m", "fgloc", "simulate", str(bases[world]), "--seed", "1", *extra,
                            "--no-progress"], check=True, capture_output=True, env=env)
            if world == "images":
                (bases[world] / "detections.csv").unlink()
        from tqdm import tqdm
        results = []
        with ThreadPoolExecutor(max(1, args.workers)) as ex:
            for a, res in zip(todo, tqdm(ex.map(lambda a: run_attack(a, bases, scratch), todo), total=len(todo),
                                         desc="attacks", unit="attack")):
                results.append((a, res))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    counts = {c: 0 for c in CLASSES}
    for a, (cls, detail) in results:
        counts[cls] += 1
        if cls != "ok":
            print(f"{cls:9s} {a.name}: {detail}")
    print(f"{len(results)} attacks: " + ", ".join(f"{counts[c]} {c}" for c in CLASSES))
    return 0 if counts["ok"] == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
