"""Run estimators on a flight folder, write their outputs (spec section 4) and the thesis's
accuracy table; and the demo: simulate the thesis flight, run every estimator available,
print Table 6.2.

The library calls behind ``fgloc ukf``, ``fgloc smooth`` (:func:`run_on_flight`) and
``fgloc demo`` (:func:`run_demo`).  The outputs of one run appear together or not at all:
they are written into a temporary folder that then takes the output folder's place
(:func:`fgloc.atomic.atomic_folder`).  summary.json carries ``input_fingerprint``, a hash
of the flight's input files (:func:`input_fingerprint`), so a later reader can tell whether
an output still belongs to the flight as it is now (:func:`output_is_current`).  The smoother is optional here:
:func:`available_estimators` finds ``fgloc.graph.smooth`` when it is importable.  The report's
estimators (every smoother mode and measurement model by name) run or are reused through
:func:`make_runner` and :func:`collect_estimators`.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from fgloc.atomic import atomic_folder, write_text
from fgloc.errors import FglocError
from fgloc.evaluation.table import THESIS_TABLE_6_2, accuracy, format_table
from fgloc.fileio import MAX_JSON_BYTES, MAX_LOG_BYTES, check_regular, read_limited
from fgloc.flight.folder import flight_inputs, read_flight
from fgloc.flight.outputs import json_safe, read_summary, read_trajectory_csv, write_estimator_outputs
from fgloc.flightdata import repeated_id_rows

#: The list of the files a run wrote into its output folder (JSON list of names): a folder
#: holding anything else is not replaced by a later run (it is not only an output folder).
OUTPUT_MANIFEST = ".fgloc-outputs"
#: What a run wrote before output folders had a manifest (and ``errors_*.png``).
LEGACY_OUTPUTS = ("trajectory.tum", "trajectory.csv", "summary.json", "xy.png", "altitude.png")
#: The lens an estimator refined, as a camera.yaml (beside its summary.json): an output too.
REFINED_CAMERA = "camera_refined.yaml"


# --------------------------------------------------------------------------- fingerprints
def input_fingerprint(flight_dir: str | Path) -> str:
    """``"sha256:<hex>"`` of a flight folder's inputs as they are now: the name, size and
    bytes of every file :func:`fgloc.flight.read_flight` reads (flight.yaml, camera,
    landmarks, telemetry, frames, detections, ground truth) and the name, size and
    modification time (ns) of every image in images/ (an image replaced by another of the
    same size changes it; hashing every image's bytes would cost a read of the whole folder).
    Any change to what an estimator would read changes it."""
    root = Path(flight_dir)
    h = hashlib.sha256(b"fgloc flight inputs v2\0")
    for key, path in sorted(flight_inputs(root).items()):
        if key == "images":
            if path.is_dir():
                for img in sorted(path.iterdir()):
                    if img.is_file():
                        st = img.stat()
                        h.update(f"image\0{img.name}\0{st.st_size}\0{st.st_mtime_ns}\0".encode(errors="surrogateescape"))
            continue
        size = check_regular(path, MAX_LOG_BYTES, FglocError)
        h.update(f"{key}\0{path.name}\0{size}\0".encode(errors="surrogateescape"))
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    return "sha256:" + h.hexdigest()


def output_is_current(flight_dir: str | Path, out_dir: str | Path) -> bool:
    """True when ``out_dir/summary.json`` was written from the flight folder as it is now (its
    ``input_fingerprint`` equals :func:`input_fingerprint` of ``flight_dir``); False when the
    inputs changed since, or the summary is missing, unreadable or has no fingerprint."""
    summary_path = Path(out_dir) / "summary.json"
    if not summary_path.is_file():
        return False
    try:
        recorded = read_summary(summary_path).get("input_fingerprint")
        return isinstance(recorded, str) and recorded == input_fingerprint(flight_dir)
    except FglocError:
        return False


def _replaceable(out: Path) -> None:
    """Refuse to replace a folder that is not an estimator's output folder (it would be deleted
    by the swap): it must not exist, be empty, or hold only the files a run wrote there (those
    its manifest lists, :data:`OUTPUT_MANIFEST`; for a folder written before manifests, a
    summary.json and the names of :data:`LEGACY_OUTPUTS`).  A user's notes, a survey or a PDF
    put there are never deleted: the run stops before estimating."""
    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir() or out.is_symlink():
        raise FglocError(f"{out}: exists and is not a folder; choose a new or empty output folder")
    entries = sorted(e.name for e in out.iterdir())
    if not entries:
        return
    own = _manifest(out)
    if own is None:
        own = {e for e in entries if e in LEGACY_OUTPUTS or fnmatch.fnmatchcase(e, "errors_*.png")}
        if "summary.json" not in own:
            own = set()
    others = [e for e in entries if e not in own and e != OUTPUT_MANIFEST]
    if others:
        raise FglocError(f"{out}: holds files that are not this estimator's outputs ({others[0]}"
                         f"{f' and {len(others) - 1} more' if len(others) > 1 else ''}); a run replaces its whole "
                         "output folder, so choose a new or empty one")


def _manifest(out: Path) -> set[str] | None:
    """The names a run wrote into ``out`` (its manifest), or None when it has none."""
    path = out / OUTPUT_MANIFEST
    if not path.is_file() or path.is_symlink():
        return None
    try:
        names = json.loads(read_limited(path, MAX_JSON_BYTES, FglocError).decode("utf-8"))
    except (FglocError, ValueError):
        return None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        return None
    return set(names)


def _write_manifest(folder: Path) -> None:
    """List every file now in ``folder`` (a run's temporary output folder) in its manifest."""
    names = sorted(e.name for e in folder.iterdir() if e.name != OUTPUT_MANIFEST)
    write_text(folder / OUTPUT_MANIFEST, json.dumps(names) + "\n")


def default_output(flight_dir: str | Path, name: str) -> Path:
    """``FLIGHT/out/<name>``, refused (:class:`FglocError`) when ``out`` or ``out/<name>`` is a
    link leading outside the flight folder: a flight never writes elsewhere."""
    from fgloc.flight.folder import inside_flight
    out = Path(flight_dir) / "out" / name
    inside_flight(flight_dir, out)
    return out


def estimator_summary(trajectory, flight=None, accuracy_figures: dict | None = None) -> dict[str, Any]:
    """summary.json content (spec section 4) for one trajectory: the required keys and, with
    ground truth, the Table 6.2 figures under ``accuracy`` (beside ``thesis_table_6_2``).
    :func:`fgloc.flight.write_estimator_outputs` adds the estimator's ``info`` itself."""
    summary: dict[str, Any] = {
        "estimator": trajectory.estimator,
        "landmark_alignment_angle": float(trajectory.o_la),
        "landmark_alignment_sigma": float(trajectory.o_la_sigma),
        "frames": int(len(trajectory)),
        "frames_with_landmarks": int(trajectory.with_landmarks.sum()),
    }
    if flight is not None:
        summary["flight"] = str(flight.root)
        info = getattr(trajectory, "info", None) or {}
        if "repeated_id_detections" not in info:      # spec v2: ids repeated within a frame, counted
            summary["repeated_id_detections"] = int(len(repeated_id_rows(flight.detections)))
    if accuracy_figures is not None:
        summary["accuracy"] = accuracy_figures
        summary["thesis_table_6_2"] = dict(THESIS_TABLE_6_2)
    return summary


def _fingerprint_or_none(flight) -> str | None:
    root = getattr(flight, "root", None)
    if root is None or not Path(root).is_dir():
        return None
    try:
        return input_fingerprint(root)
    except (FglocError, OSError):
        return None


def refined_camera(camera, calibration: dict | None):
    """camera.yaml's :class:`~fgloc.flightdata.Camera` with the lens a run refined
    (``calibration`` of its summary.json: ``intrinsics`` and their posterior
    ``intrinsics_sigma``; a refined ``readout_time`` too), or None when the run refined no
    lens.  Coefficients the run held keep camera.yaml's value and sigma (0 when it has none)."""
    from fgloc.camera import INTRINSICS, with_intrinsics

    cal = calibration or {}
    lens, post = cal.get("intrinsics"), cal.get("intrinsics_sigma")
    if not isinstance(lens, dict) or not isinstance(post, dict):
        return None
    refined = with_intrinsics(camera, [float(lens[k]) for k in INTRINSICS])
    n = len(np.ravel(camera.dist))
    sigma = (np.zeros(4 + n) if camera.intrinsics_sigma is None
             else np.array(camera.intrinsics_sigma, float))
    sigma[:4] = [float(post[k]) for k in INTRINSICS[:4]]
    m = min(4, n)
    sigma[4:4 + m] = [float(post[k]) for k in INTRINSICS[4:4 + m]]
    out = dataclasses.replace(camera, K=refined.K, dist=refined.dist[:n], intrinsics_sigma=sigma)
    if isinstance(cal.get("readout_time"), (int, float)) and "readout_time_sigma" in cal:
        out = dataclasses.replace(out, readout_time=float(cal["readout_time"]))
    return out


def _write_run_files(flight, trajectory, folder: Path, fingerprint: str | None):
    from fgloc.flight import write_camera

    acc = accuracy(trajectory, flight.groundtruth) if flight.groundtruth is not None else None
    summary = estimator_summary(trajectory, flight, acc)
    if fingerprint is not None:
        summary["input_fingerprint"] = fingerprint
    write_estimator_outputs(trajectory, folder, summary)
    camera = refined_camera(flight.camera, (getattr(trajectory, "info", None) or {}).get("calibration"))
    if camera is not None:
        write_camera(camera, Path(folder) / REFINED_CAMERA)
    return summary, acc


def write_run(flight, trajectory, out_dir: str | Path,
              fingerprint: str | None = None) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Write ``trajectory`` (spec section 4) into ``out_dir`` with the Table 6.2 figures in
    summary.json when the flight has ground truth, and ``input_fingerprint`` (``fingerprint``,
    default :func:`input_fingerprint` of ``flight.root``).  The files replace ``out_dir`` as
    one set (:func:`fgloc.atomic.atomic_folder`).  Returns (summary, accuracy or None)."""
    out = Path(out_dir)
    _replaceable(out)
    fp = fingerprint if fingerprint is not None else _fingerprint_or_none(flight)
    with atomic_folder(out) as tmp:
        done = _write_run_files(flight, trajectory, tmp, fp)
        _write_manifest(tmp)
        return done


def write_plots(flight, trajectories, out_dir: str | Path, prefix: str = "") -> list[Path]:
    """The thesis's figures for ``trajectories`` (a list of Trajectory) as PNGs in
    ``out_dir``: ``xy.png`` (Fig. 6.8: XY with k-sigma ellipses over the landmarks),
    ``altitude.png`` (Fig. 6.9) and, with ground truth, ``errors_<estimator>.png``
    (Fig. 6.10/6.11a: per-axis error with k-sigma bands); k, the ellipse spacing, the dpi and
    the ground-truth tolerance from ``configs/evaluation.yaml`` (as the report).  Uses
    :mod:`fgloc.evaluation.plots` (matplotlib, Agg)."""
    from fgloc.evaluation import plots
    from fgloc.evaluation.metrics import evaluate_trajectory
    from fgloc.evaluation.settings import load_evaluation_config
    from fgloc.frames import quat_to_matrix

    cfg = load_evaluation_config()          # k sigma, ellipse spacing, dpi and tolerance of the report
    out_dir = Path(out_dir)
    gt = flight.groundtruth
    written = []
    ref = None if gt is None else (gt.t, gt.p_L)
    figures = [("xy.png", plots.plot_xy(trajectories, ref, flight.landmarks, cfg.ellipse_every, cfg.sigma_k)),
               ("altitude.png", plots.plot_altitude(trajectories, ref, cfg.sigma_k))]
    if gt is not None:
        R_ref = None if gt.q_L_B is None else quat_to_matrix(gt.q_L_B)
        for tr in trajectories:
            try:
                ev = evaluate_trajectory(tr, gt.t, gt.p_L, R_ref, max_dt=cfg.flight_max_dt)
            except ValueError:                    # no estimate time near the ground truth
                continue
            figures.append((f"errors_{tr.estimator}.png", plots.plot_axis_errors(ev, cfg.sigma_k)))
    for name, fig in figures:
        p = out_dir / f"{prefix}{name}"
        plots.save_figure(fig, p, dpi=cfg.figure_dpi)
        written.append(p)
    return written


# --------------------------------------------------------------------------- estimators
MEASUREMENT_MODELS = ("thesis", "propagated", "corners")
SMOOTHER_MODES = ("batch", "fixed-lag")



@dataclass
class EstimatorRun:
    """One estimator's result on the flight."""

    name: str
    trajectory: Any                      # fgloc.trajectory.Trajectory
    source: str                          # "run" or the reused folder
    seconds: float = float("nan")
    ukf_run: Any = None                  # ukf_baseline.UkfRun when run here


def estimator_names(models: Sequence[str] = MEASUREMENT_MODELS, smoother_modes: Sequence[str] = SMOOTHER_MODES,
                    ukf: bool = True) -> list[str]:
    """Output names of the estimators a report asks for."""
    for m in models:
        if m not in MEASUREMENT_MODELS:
            raise FglocError(f"unknown measurement model {m!r} (expected one of {', '.join(MEASUREMENT_MODELS)})")
    for m in smoother_modes:
        if m not in SMOOTHER_MODES:
            raise FglocError(f"unknown smoother mode {m!r} (expected one of {', '.join(SMOOTHER_MODES)})")
    return (["ukf"] if ukf else []) + [f"smoother-{mode}-{model}" for mode in smoother_modes for model in models]


def make_runner(name: str, ukf_config_path: str | Path | None = None,
                smoother_config_path: str | Path | None = None) -> Callable:
    """``runner(flight, progress) -> (Trajectory, ukf_run or None)`` for an estimator name.

    Raises
    ------
    FglocError when the estimator's module is not available.
    """
    if name == "ukf":
        try:
            from ukf_baseline import load_ukf_config, run_ukf_detailed
        except ImportError as exc:
            raise FglocError(f"ukf: ukf_baseline is not available ({exc})") from None
        cfg = load_ukf_config(ukf_config_path)

        def run_ukf(flight, progress):
            run = run_ukf_detailed(flight, cfg, progress=progress)
            return run.trajectory, run
        return run_ukf
    if not name.startswith("smoother-"):
        raise FglocError(f"unknown estimator {name!r}")
    mode, _, model = name[len("smoother-"):].rpartition("-")
    try:
        from fgloc.graph import load_smoother_config, smooth
    except ImportError as exc:
        raise FglocError(f"{name}: fgloc.graph.smooth is not available ({exc})") from None
    base = load_smoother_config(smoother_config_path)
    cfg = dataclasses.replace(base, measurement=dataclasses.replace(base.measurement, model=model))

    def run_smoother(flight, progress):
        return smooth(flight, cfg, mode=mode, progress=progress), None
    return run_smoother


class StaleOutput(FglocError):
    """An estimator output folder written from other inputs than the flight folder's now."""


def _reuse(flight_dir: Path, name: str):
    """The trajectory in ``FLIGHT/out/<name>/`` with its summary.json (when present) as
    ``info`` (calibration, warnings, counts), or None.  Raises :class:`StaleOutput` when its
    summary.json's input fingerprint is not the flight's as it is now."""
    path = flight_dir / "out" / name / "trajectory.csv"
    if not path.is_file():
        return None
    if not output_is_current(flight_dir, path.parent):
        raise StaleOutput(f"{path.parent}: written from other inputs than {flight_dir} holds now "
                          "(summary.json input_fingerprint)")
    tr = read_trajectory_csv(path)
    summary_path = path.with_name("summary.json")
    info = read_summary(summary_path) if summary_path.is_file() else {}
    return dataclasses.replace(tr, estimator=name, info={**(tr.info or {}), **info})


def _same_smoother_output(flight, flight_dir: Path, name: str, smoother_config):
    """(folder, Trajectory) of ``fgloc smooth``'s own current output (``FLIGHT/out/smoother-<mode>/``)
    when it is what the report's ``name`` (``smoother-<mode>-<model>``) would compute: the
    bundled config, that measurement model, the calibration on, the readout and landmarks
    refined only as the bundled config does; else None."""
    if smoother_config is not None or not name.startswith("smoother-"):
        return None
    mode, _, model = name[len("smoother-"):].rpartition("-")
    folder = flight_dir / "out" / f"smoother-{mode}"
    try:
        tr = _reuse(flight_dir, folder.name)
        from fgloc.graph import load_smoother_config
        cfg = load_smoother_config()
    except (FglocError, ImportError):
        return None
    info = (tr.info if tr is not None else None) or {}
    if tr is None or not info.get("calibration_enabled") or info.get("measurement_model") != model:
        return None
    cal = info.get("calibration") or {}
    readout = "readout_time_sigma" in cal
    refine = (cfg.refinement.enabled is True
              or (cfg.refinement.enabled == "auto" and flight.landmarks.placement_sigma is not None))
    if readout != bool(cfg.calibration.rolling_shutter.estimate_readout and info.get("rolling_shutter_modelled")) \
            or bool(info.get("landmarks_refined")) != refine:
        return None
    return folder, tr


def collect_estimators(flight, flight_dir: Path | None, names: Sequence[str], estimators_dir: Path, rerun: bool = False,
                       progress: bool = True, ukf_config: str | Path | None = None,
                       smoother_config: str | Path | None = None,
                       echo: Callable[[str], None] = lambda s: None) -> tuple[dict[str, EstimatorRun], dict[str, str]]:
    """Run or reuse each estimator; outputs of runs go to ``estimators_dir/<name>/``.
    Returns ({name: EstimatorRun}, {name: reason skipped})."""
    runs: dict[str, EstimatorRun] = {}
    skipped: dict[str, str] = {}
    for name in names:
        if not rerun and flight_dir is not None:
            try:
                tr = _reuse(flight_dir, name)
            except StaleOutput as exc:
                echo(f"report: {exc}: running it again")
                tr = None
            except FglocError as exc:
                skipped[name] = f"cannot reuse {flight_dir / 'out' / name}: {exc}"
                continue
            if tr is not None:
                runs[name] = EstimatorRun(name, tr, str(flight_dir / "out" / name))
                echo(f"report: reusing {flight_dir / 'out' / name}/")
                continue
        same = (_same_smoother_output(flight, flight_dir, name, smoother_config)
                if not rerun and flight_dir is not None else None)
        if same is not None:
            runs[name] = EstimatorRun(name, dataclasses.replace(same[1], estimator=name), str(same[0]))
            echo(f"report: reusing {same[0]}/ for {name} (the same smoother, model and calibration)")
            continue
        try:
            runner = make_runner(name, ukf_config, smoother_config)
            echo(f"report: running {name} ...")
            t0 = time.perf_counter()
            tr, detail = runner(flight, progress)
            secs = time.perf_counter() - t0
        except FglocError as exc:
            skipped[name] = str(exc)
            echo(f"report: {name} skipped: {exc}")
            continue
        except Exception as exc:  # noqa: BLE001 - one broken estimator must not sink the report
            skipped[name] = f"failed with {type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
            echo(f"report: {name} FAILED ({skipped[name]})")
            continue
        if tr.estimator != name:
            tr = dataclasses.replace(tr, estimator=name)
        write_run(flight, tr, estimators_dir / name)
        runs[name] = EstimatorRun(name, tr, "run", secs, detail)
    if flight_dir is not None and (flight_dir / "out").is_dir() and not rerun:
        for sub in sorted((flight_dir / "out").iterdir()):
            if sub.name in runs or sub.name in skipped or not (sub / "trajectory.csv").is_file():
                continue
            try:
                runs[sub.name] = EstimatorRun(sub.name, _reuse(flight_dir, sub.name), str(sub))
            except FglocError as exc:
                skipped[sub.name] = f"cannot reuse {sub}: {exc}"
    return runs, skipped


def _run_ukf(flight, progress: bool, ukf_config=None):
    from ukf_baseline import load_ukf_config, run_ukf
    return run_ukf(flight, ukf_config if ukf_config is not None else load_ukf_config(), progress=progress)


def available_estimators() -> dict[str, Callable]:
    """{output name: callable(flight, progress) -> Trajectory} of the estimators installed:
    always the thesis UKF; the factor-graph smoother (batch) when ``fgloc.graph`` provides
    ``smooth`` and ``load_smoother_config`` (the smoother package's hook)."""
    found: dict[str, Callable] = {"ukf": lambda flight, progress: _run_ukf(flight, progress)}
    try:
        from fgloc.graph import load_smoother_config, smooth   # optional: the smoother package
    except ImportError:
        return found

    def _smooth(flight, progress):
        return smooth(flight, load_smoother_config(), mode="batch", progress=progress)

    found["smoother-batch"] = _smooth
    return found


@dataclass(frozen=True)
class FlightRun:
    """What :func:`run_on_flight` did: the flight read, the trajectory, where it was written,
    its summary.json content and the Table 6.2 figures (None without ground truth)."""

    flight: Any
    trajectory: Any
    out_dir: Path
    summary: dict[str, Any]
    accuracy: dict[str, Any] | None


def run_on_flight(flight_dir: str | Path, estimate: Callable, out_dir: str | Path | None = None,
                  progress: bool = True, plots: bool = True, on_detect: Callable | None = None) -> FlightRun:
    """One estimator on one flight folder, as ``fgloc ukf`` and ``fgloc smooth`` run it.

    The folder is read once (:func:`fgloc.flight.read_flight`, images left to the detector);
    detection runs when the flight has images but no current detections.csv and hands back
    the flight with its detections (:func:`fgloc.vision.pipeline.flight_with_detections`;
    ``on_detect`` gets its report), then ``estimate(flight) -> Trajectory``, the spec's outputs in ``out_dir`` (default
    ``FLIGHT/out/<estimator>/``) and, with ``plots``, the figures of :func:`write_plots` --
    all written into a temporary folder that then replaces ``out_dir`` (an interrupted run
    leaves the previous outputs whole).  ``out_dir`` must be new, empty or an earlier output
    folder (:class:`~fgloc.errors.FglocError` otherwise, before estimating).
    """
    from fgloc.vision.pipeline import flight_with_detections

    flight = read_flight(flight_dir, detections=False)
    flight = flight_with_detections(flight, progress=progress, on_report=on_detect)
    fingerprint = input_fingerprint(flight_dir)          # the inputs as the estimator reads them
    if out_dir is not None:                              # refuse before a long estimation
        _replaceable(Path(out_dir))
    else:
        default_output(flight_dir, "")
    traj = estimate(flight)
    out = Path(out_dir) if out_dir is not None else default_output(flight_dir, traj.estimator)
    _replaceable(out)
    with atomic_folder(out) as tmp:                      # every output appears at once, or none
        summary, acc = _write_run_files(flight, traj, tmp, fingerprint)
        if plots:
            write_plots(flight, [traj], tmp)
        _write_manifest(tmp)
    return FlightRun(flight, traj, out, summary, acc)


@dataclass
class DemoResult:
    flight_dir: Path
    accuracy: dict[str, dict[str, Any]] = field(default_factory=dict)
    summaries: dict[str, dict[str, Any]] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    table: str = ""
    summary_path: Path | None = None
    plots: list[Path] = field(default_factory=list)
    ladder: list[dict[str, Any]] = field(default_factory=list)


def run_demo(out_dir: str | Path = "fgloc-demo", seed: int = 0, config: str | Path | None = None,
             progress: bool = True, estimators: dict[str, Callable] | None = None,
             echo: Callable[[str], None] | None = None, plots: bool = True,
             ladder_seeds: int = 3) -> DemoResult:
    """Simulate the thesis flight (``simulation:`` of ``config``, default
    ``configs/thesis_sim.yaml``) into ``out_dir``, read it back as any flight folder, run the
    estimators (default :func:`available_estimators`) writing ``out_dir/out/<name>/`` and
    ``out_dir/summary.json`` with Table 6.2 for each beside the thesis's figures, and (with
    ``plots``) the figures of :func:`write_plots` for all estimators in ``out_dir/plots/``.

    Then the ladder of :mod:`fgloc.ladder` on ``ladder_seeds`` seeds from ``seed`` (0: none):
    the thesis as stated, as implemented, and in a real flight's world, up to fgloc's default;
    its first seed's real-world flight is written to ``out_dir/real``.  An estimator that
    raises :class:`~fgloc.errors.FglocError` is reported in ``skipped``; the others still run.
    """
    from fgloc.config import config_path
    from fgloc.sim import load_sim_config, simulate, write_simulation
    from ukf_baseline import load_ukf_config

    echo = echo or (lambda s: None)
    out_dir = Path(out_dir)
    cfg_path = config_path(config if config is not None else "thesis_sim.yaml")
    sim_cfg = load_sim_config(cfg_path)
    echo(f"simulating the thesis flight (seed {seed}) into {out_dir}/")
    sim = simulate(sim_cfg, seed)
    write_simulation(sim, out_dir)
    flight = read_flight(out_dir)
    if estimators is None:
        estimators = available_estimators()
        ukf_cfg = load_ukf_config(cfg_path)
        estimators["ukf"] = lambda fl, pr: _run_ukf(fl, pr, ukf_cfg)
    result = DemoResult(flight_dir=out_dir)
    trajectories = []
    for name, run in estimators.items():
        echo(f"running {name} ...")
        try:
            traj = run(flight, progress)
        except FglocError as exc:
            result.skipped[name] = str(exc)
            echo(f"{name}: skipped ({exc})")
            continue
        trajectories.append(traj)
        summary, acc = write_run(flight, traj, out_dir / "out" / name)
        result.summaries[name] = summary
        if acc is not None:
            result.accuracy[name] = acc
    if plots and trajectories:
        result.plots = write_plots(flight, trajectories, out_dir / "plots")
    result.table = format_table(result.accuracy)
    if ladder_seeds:
        from fgloc.ladder import format_ladder, run_ladder
        echo(f"the ladder: the thesis as stated, as implemented and in a real flight ({ladder_seeds} seeds)")
        lad = run_ladder(out_dir, seeds=tuple(range(seed, seed + ladder_seeds)), echo=echo, progress=progress)
        result.ladder = lad.rows
        result.table += "\n\n" + format_ladder(lad.rows)
    demo_summary = {
        "flight": str(out_dir), "seed": int(seed), "config": str(cfg_path),
        "thesis_table_6_2": dict(THESIS_TABLE_6_2),
        "accuracy": result.accuracy, "skipped": result.skipped,
        "landmark_alignment_angle_true": float(sim.truth.o_la),
        "ladder": result.ladder,
        "estimators": {k: {kk: v[kk] for kk in ("landmark_alignment_angle", "landmark_alignment_sigma",
                                                  "frames", "frames_with_landmarks")}
                       for k, v in result.summaries.items()},
    }
    result.summary_path = write_text(out_dir / "summary.json", json.dumps(json_safe(demo_summary), indent=2) + "\n")
    return result
