"""``fgloc campaign DIR``: solo solves, the joint solve, every flight's outputs, the campaign's
summary.json (the shared constants per site and drone with their sigmas, spec section 5's
keys; every flight solo vs in the campaign; flights that disagree), the refined
landmarks.yaml and camera.yaml of each site and drone, and a plot."""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import gtsam
import numpy as np

from fgloc.atomic import write_text
from fgloc.camera import INTRINSICS
from fgloc.campaign.config import Campaign
from fgloc.campaign.executor import Executor
from fgloc.campaign.flightjob import output_job
from fgloc.campaign.solve import OUT_DIR, joint_solve, prepare
from fgloc.graph.config import SmootherConfig, load_smoother_config
from fgloc.graph.keys import SITE_STRIDE
from fgloc.stats import chi2_cdf, chi2_ppf

#: The campaign's summary, in the campaign folder (``fgloc smooth --calibration`` reads it).
SUMMARY_FILE = "summary.json"
#: A flight whose shared-variable innovation exceeds this chi-square quantile disagrees.
DISAGREEMENT_PROBABILITY = 0.999
#: Directions of the shared variables a flight informs by less than this share of their prior
#: information are left out of its innovation (it does not observe them).
UNSEEN_INFORMATION = 1e-6


@dataclass
class CampaignRun:
    summary: dict
    result: object
    solos: list
    outputs: list


def _innovation(Hf, eta, Hr, D) -> tuple[float, int]:
    """(chi2, dof) of one flight's ``(H_f, eta_f)`` against the rest's information ``H_r``."""
    Hw = D[:, None] * Hf * D[None, :]
    w, V = np.linalg.eigh(0.5 * (Hw + Hw.T))
    keep = w > UNSEEN_INFORMATION
    proj = V[:, keep].T @ (D * eta)
    chi_f = float(np.sum(proj ** 2 / w[keep]))
    try:
        chi_r = float(eta @ np.linalg.solve(Hr, eta))
    except np.linalg.LinAlgError:
        chi_r = float("nan")
    return chi_f + chi_r, int(keep.sum())


def disagreement(result) -> list[dict]:
    """Per flight, the normalised innovation of its shared-variable information against the
    rest of the campaign at the joint solution: with the flight's reduced quadratic
    ``(H_f, eta_f)`` and the rest's information ``H_r = H - H_f`` (other flights and the
    priors), the flight alone would move the shared variables by ``H_f^+ eta_f`` and the
    rest by ``-H_r^-1 eta_f`` (the gradient sums to zero), so their difference has
    ``chi2 = eta_f' (H_f^+ + H_r^-1) eta_f`` with ``rank(H_f)`` degrees of freedom (computed
    in prior-whitened coordinates; directions the flight barely informs are left out).

    A flight that disagrees pulls the joint solution towards itself, so the flights that
    agree with each other look off too: the worst flight (smallest p-value) beyond
    :data:`DISAGREEMENT_PROBABILITY` is named and its information taken out (the rest's
    solution moved by the linearised step ``(H - H_b)^-1 (-eta_b)``, every other flight's
    ``eta_f`` by ``-H_f`` times it), and the test repeated on the others."""
    lay = result.layout
    H_tot = np.linalg.inv(result.covariance)
    D = lay.sigma
    Hs, etas = [], []
    for keys, r in zip(lay.flight_keys, result.last):
        idx = lay.index(keys)
        Hf = np.zeros_like(H_tot)
        Hf[np.ix_(idx, idx)] = r["H"]
        eta = np.zeros(lay.size)
        eta[idx] = r["eta"]
        Hs.append(Hf)
        etas.append(eta)
    out = [None] * len(Hs)
    active = list(range(len(Hs)))
    while active:
        stats = {}
        for f in active:
            chi2, dof = _innovation(Hs[f], etas[f], H_tot - Hs[f], D)
            p = 1.0 - chi2_cdf(chi2, dof) if dof else float("nan")
            stats[f] = {"chi2": chi2, "dof": dof, "p_value": p,
                        "disagrees": bool(dof and chi2 > chi2_ppf(DISAGREEMENT_PROBABILITY, dof))}
        bad = [f for f in active if stats[f]["disagrees"]]
        if not bad or len(active) < 3:
            for f in active:
                # two flights that disagree: which one moved cannot be told (both flagged inconsistent)
                out[f] = dict(stats[f], disagrees=False, inconsistent=stats[f]["disagrees"]) \
                    if len(active) < 3 else stats[f]
            break
        b = min(bad, key=lambda f: (stats[f]["p_value"], -stats[f]["chi2"] / max(stats[f]["dof"], 1)))
        out[b] = stats[b]
        active.remove(b)
        H_rest = H_tot - Hs[b]
        step = np.linalg.solve(H_rest, -etas[b])
        for f in active:
            etas[f] = etas[f] - Hs[f] @ step
        H_tot = H_rest
    return out


def _groups(campaign: Campaign, result):
    """site -> {landmark id: (position slice, yaw slice or None)}, drone -> {lens, readout slices}."""
    lay = result.layout
    sites: dict[int, dict] = {i: {} for i in range(len(campaign.sites))}
    drones: dict[int, dict] = {i: {} for i in range(len(campaign.drones))}
    for key in lay.keys:
        sym = gtsam.Symbol(key)
        c, i = chr(sym.chr()), sym.index()
        if c in "ly":
            site, lid = divmod(i, SITE_STRIDE)
            sites[site].setdefault(lid, {})["position" if c == "l" else "yaw"] = lay.slice(key)
        elif c == "k":
            drones[i]["intrinsics"] = lay.slice(key)
        elif c == "s":
            drones[i]["readout_time"] = lay.slice(key)
        elif c == "n":
            drones[i]["mount_mean"] = lay.slice(key)
    return sites, drones


def shared_summary(campaign: Campaign, result) -> tuple[dict, dict]:
    """(sites, drones): each group's constants with sigmas (spec section 5's keys)."""
    s, mean = result.shared, result.layout.mean
    sig = np.sqrt(np.clip(np.diag(result.covariance), 0, None))
    sites, drones = _groups(campaign, result)
    out_sites, out_drones = {}, {}
    for si, lms in sites.items():
        g = {"landmark_offsets": {}, "landmark_offsets_sigma": {}, "landmark_positions": {}}
        for lid in sorted(lms):
            d = lms[lid]
            if "position" in d:
                sl = d["position"]
                g["landmark_positions"][str(lid)] = [float(v) for v in s[sl]]
                g["landmark_offsets"][str(lid)] = [float(v) for v in s[sl] - mean[sl]]
                g["landmark_offsets_sigma"][str(lid)] = [float(v) for v in sig[sl]]
            if "yaw" in d:
                sl = d["yaw"]
                g.setdefault("landmark_yaws", {})[str(lid)] = float(s[sl][0])
                g.setdefault("landmark_yaw_offsets", {})[str(lid)] = float(s[sl][0] - mean[sl][0])
                g.setdefault("landmark_yaw_offsets_sigma", {})[str(lid)] = float(sig[sl][0])
        out_sites[campaign.sites[si]] = g
    for di, d in drones.items():
        g = {}
        if "intrinsics" in d:
            sl = d["intrinsics"]
            g["intrinsics"] = dict(zip(INTRINSICS, (float(v) for v in s[sl])))
            g["intrinsics_change"] = dict(zip(INTRINSICS, (float(v) for v in s[sl] - mean[sl])))
            g["intrinsics_sigma"] = dict(zip(INTRINSICS, (float(v) for v in sig[sl])))
        if "readout_time" in d:
            sl = d["readout_time"]
            g["readout_time"], g["readout_time_sigma"] = float(s[sl][0]), float(sig[sl][0])
        if "mount_mean" in d:                # the mean camera misalignment over the drone's flights (spec section 5)
            sl = d["mount_mean"]
            g["camera_misalignment_mean"] = [float(v) for v in s[sl]]
            g["camera_misalignment_mean_sigma"] = [float(v) for v in sig[sl]]
        out_drones[campaign.drones[di]] = g
    return out_sites, out_drones


def _flight_shared_calibration(site: dict, drone: dict, keys_seen: set) -> dict:
    out = {}
    for k in ("intrinsics", "intrinsics_change", "intrinsics_sigma", "readout_time", "readout_time_sigma"):
        if k in drone:
            out[k] = drone[k]
    for k in ("landmark_offsets", "landmark_offsets_sigma", "landmark_yaw_offsets", "landmark_yaw_offsets_sigma"):
        if k in site:
            out[k] = {i: v for i, v in site[k].items() if int(i) in keys_seen}
    return out


def write_refined_files(campaign: Campaign, sites: dict, drones: dict, out: Path) -> list[Path]:
    """``out/<site>/landmarks.yaml`` and ``out/<drone>/camera.yaml``: a flight's declared files
    with the campaign's estimates; the sigmas as ``placement_sigma`` (the largest horizontal
    position sigma of the refined sheets) and comments per landmark / lens parameter."""
    from dataclasses import replace

    from fgloc.camera import with_intrinsics
    from fgloc.flight import read_camera, read_landmarks, write_camera, write_landmarks

    written = []
    for name, g in sites.items():
        f = next(fl for fl in campaign.flights if fl.site == name)
        lmap = read_landmarks(f.folder / "landmarks.yaml")
        pos, yaws = g["landmark_positions"], g.get("landmark_yaws", {})
        lms = tuple(replace(lm, position=np.asarray(pos.get(str(lm.id), lm.position), float),
                            yaw=float(yaws.get(str(lm.id), lm.yaw))) for lm in lmap.landmarks)
        sig = [max(v[:2]) for v in g["landmark_offsets_sigma"].values()]
        refined = replace(lmap, landmarks=lms, placement_sigma=float(max(sig)) if sig else lmap.placement_sigma)
        path = out / name / "landmarks.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_landmarks(refined, path)
        notes = "".join(f"#   id {i}: position sigma {_mm(v)} mm" + (
            f", yaw sigma {g['landmark_yaw_offsets_sigma'][i]:.2e} rad" if i in g.get("landmark_yaw_offsets_sigma", {})
            else "") + "\n" for i, v in g["landmark_offsets_sigma"].items())
        write_text(path, f"# refined by fgloc campaign ({campaign.name}, site {name}); 1-sigma:\n" + notes
                   + path.read_text())
        written.append(path)
    for name, g in drones.items():
        f = next(fl for fl in campaign.flights if fl.drone == name)
        cam = read_camera(f.folder / "camera.yaml")
        if "intrinsics" in g:
            lens = with_intrinsics(cam, [g["intrinsics"][k] for k in INTRINSICS])
            cam = replace(cam, K=np.asarray(lens.K, float), dist=np.asarray(lens.dist, float))
        if "readout_time" in g:
            cam = replace(cam, readout_time=g["readout_time"])
        path = out / name / "camera.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_camera(cam, path)
        notes = "".join(f"#   {k}: {v:.6g}\n" for k, v in g.get("intrinsics_sigma", {}).items())
        if "readout_time_sigma" in g:
            notes += f"#   readout_time: {g['readout_time_sigma']:.3g} s\n"
        write_text(path, f"# refined by fgloc campaign ({campaign.name}, drone {name}); 1-sigma:\n" + notes
                   + path.read_text())
        written.append(path)
    return written


def _mm(v) -> str:
    return "[" + ", ".join(f"{1000 * x:.2f}" for x in v) + "]"


def run_campaign(campaign: Campaign, config: SmootherConfig | None = None, workers: int | None = None,
                 scheduler=None, progress: bool = False, stop_after_jobs: int | None = None) -> CampaignRun:
    """Solve ``campaign`` and write its outputs (module doc)."""
    cfg = config if config is not None else load_smoother_config()
    out = campaign.root / OUT_DIR
    t_start = time.perf_counter()
    with Executor(workers, scheduler) as ex:
        solos, specs, layout, salt, solo_wall = prepare(campaign, cfg, ex, out)
        result = joint_solve(specs, layout, ex, cfg, salt, progress, stop_after_jobs)
        sites, drones = shared_summary(campaign, result)
        H_tot = np.linalg.inv(result.covariance)
        jobs = []
        for f, spec, keys, r in zip(campaign.flights, specs, layout.flight_keys, result.last):
            idx = layout.index(keys)
            H_rest = H_tot[np.ix_(idx, idx)] - r["H"]
            ids = {gtsam.Symbol(k).index() % SITE_STRIDE for k in keys if chr(gtsam.Symbol(k).chr()) == "l"}
            extra = {"campaign": str(campaign.path),
                     "shared_calibration": _flight_shared_calibration(sites[f.site], drones[f.drone], ids)}
            jobs.append((spec, result.point, layout.values(result.shared, keys), H_rest,
                         str(f.folder / "out" / "campaign"), extra))
        outputs = ex.map(output_job, jobs)
        backend, n_workers = ex.backend, ex.workers
    dis = disagreement(result)
    rows, warnings = [], []
    for f, solo, o, d in zip(campaign.flights, solos, outputs, dis):
        row = {"flight": f.name, "site": f.site, "drone": f.drone,
               "solo_position_rmse": solo.get("position_rmse"), "campaign_position_rmse": o["position_rmse"],
               "campaign_nees": o["nees"], "solo_solve_s": solo.get("solve_s"),
               "o_la": o["o_la"], "o_la_sigma": o["o_la_sigma"],
               "solo_time_offset": solo["calibration"].get("time_offset"),
               "campaign_time_offset": o["calibration"].get("time_offset"),
               "campaign_camera_misalignment": o["calibration"].get("camera_misalignment"),
               "shared_chi2": d["chi2"], "shared_dof": d["dof"], "shared_p_value": d["p_value"],
               "disagrees": d["disagrees"]}
        rows.append(row)
        if d["disagrees"]:
            warnings.append(f"{f.name}: disagrees with the rest of the campaign on the shared {f.site} map / "
                            f"{f.drone} lens (chi-square {d['chi2']:.1f} on {d['dof']} dof, p = {d['p_value']:.1e}): "
                            "sheets moved or the camera changed between flights? Solve it alone or leave it out")
    pair = [f.name for f, d in zip(campaign.flights, dis) if d.get("inconsistent")]
    if pair:
        warnings.append(f"{' and '.join(pair)} disagree on the shared map / lens and no third flight tells which "
                        "one changed: check them")
    first_site, first_drone = campaign.sites[0], campaign.drones[0]
    calibration = dict(sites[first_site])
    calibration.update(drones[first_drone])
    summary = {
        "estimator": "smoother-campaign",
        # spec section 4's keys over the campaign (O_LA is each flight's own: per_flight)
        "landmark_alignment_angle": None, "landmark_alignment_sigma": None,
        "frames": int(sum(o["frames"] for o in outputs)),
        "frames_with_landmarks": int(sum(o["frames_with_landmarks"] for o in outputs)),
        "campaign": campaign.name, "flights": len(campaign.flights),
        "calibration": calibration, "sites": sites, "drones": drones, "per_flight": rows,
        "iterations": result.iterations, "trials": result.trials, "lm_stop": result.stop,
        "final_error": result.cost, "shared_dimension": layout.size,
        "linearisations_computed": result.computed, "linearisations_reused": result.reused,
        "backend": backend, "workers": n_workers, "iteration_s": result.iteration_s,
        "solo_wall_s": solo_wall, "total_s": time.perf_counter() - t_start, "warnings": warnings,
    }
    from fgloc.flight import json_safe
    write_text(campaign.root / SUMMARY_FILE, json.dumps(json_safe(summary), indent=2, allow_nan=False) + "\n")
    write_refined_files(campaign, sites, drones, out)
    _plot(rows, out / "plots" / "rmse_solo_vs_campaign.png")
    return CampaignRun(summary=summary, result=result, solos=solos, outputs=outputs)


def _plot(rows, path: Path) -> None:
    """Per flight 3-D RMSE, solo beside campaign (when the flights have ground truth)."""
    if not rows or rows[0]["solo_position_rmse"] is None:
        return
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from fgloc.atomic import atomic_path

    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(max(5, 0.6 * len(rows) + 2), 3.5))
    ax.bar(x - 0.2, [1000 * r["solo_position_rmse"] for r in rows], 0.4, label="solo")
    ax.bar(x + 0.2, [1000 * (r["campaign_position_rmse"] or np.nan) for r in rows], 0.4, label="campaign")
    ax.set_xticks(x, [r["flight"] for r in rows], rotation=45, ha="right")
    ax.set_ylabel("3-D position RMSE (mm)")
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
