"""Print fgloc's APE next to evo's on the real trajectory pairs in ../shared/data/trajectories.

    python evaluation/ape_vs_evo.py

Needs evo (the `test` extra).  For each pair and alignment (none, se3, sim3): the number of
associated pairs and the APE RMSE (m) by fgloc and by evo's library, and their difference.
"""
from __future__ import annotations

import copy
import sys
from pathlib import Path

from fgloc.evaluation.compare import compare_files

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "trajectories"
PAIRS = [("euroc", "V102_groundtruth.csv", "V102.txt"), ("tum", "freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt")]


def main() -> int:
    try:
        from evo.core import metrics, sync
        from evo.tools import file_interface
    except ImportError:
        print("evo is not installed (pip install 'fgloc[test]')", file=sys.stderr)
        return 1
    print(f"{'pair':<8}{'align':<7}{'pairs':>6}{'fgloc rmse [m]':>18}{'evo rmse [m]':>18}{'diff [m]':>12}")
    for kind, ref_name, est_name in PAIRS:
        read_ref = file_interface.read_euroc_csv_trajectory if kind == "euroc" else file_interface.read_tum_trajectory_file
        ref, est = sync.associate_trajectories(read_ref(str(DATA / ref_name)),
                                               file_interface.read_tum_trajectory_file(str(DATA / est_name)), max_diff=0.01)
        for mode in ("none", "se3", "sim3"):
            e = copy.deepcopy(est)
            if mode != "none":
                e.align(ref, correct_scale=(mode == "sim3"))
            ape = metrics.APE(metrics.PoseRelation.translation_part)
            ape.process_data((ref, e))
            evo_rmse = ape.get_statistic(metrics.StatisticsType.rmse)
            ours = compare_files(DATA / ref_name, DATA / est_name, align=mode).summary
            print(f"{kind:<8}{mode:<7}{ours['pairs']:>6}{ours['ape_rmse']:>18.12f}{evo_rmse:>18.12f}"
                  f"{ours['ape_rmse'] - evo_rmse:>12.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
