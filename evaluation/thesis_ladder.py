"""The thesis ladder, long version: every rung of ``fgloc demo``'s ladder (fgloc.ladder) over
``--seeds`` seeds, mean |error| per axis with its spread over seeds (1 sigma), beside the
thesis figure each rung answers (Table 6.2: its simulation; Table 7.1: its flight tests).

    python evaluation/thesis_ladder.py [--seeds 10]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fgloc.ladder import format_ladder, run_ladder        # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    args = ap.parse_args(argv)
    res = run_ladder(None, seeds=tuple(range(args.first_seed, args.first_seed + args.seeds)),
                     echo=lambda s: print(s, file=sys.stderr))
    print(format_ladder(res.rows))
    print(f"\nspread over {args.seeds} seeds (mean +- 1 sigma, cm; yaw/pitch/roll deg):")
    for row in res.rows:
        accs = [a for a in res.per_seed[row["name"]] if a]
        xyz = np.array([[a[k] for k in ("x_cm", "y_cm", "z_cm")] for a in accs], float)
        ang = np.array([[a[k] for k in ("yaw_deg", "pitch_deg", "roll_deg")] for a in accs], float)
        print(f"  {row['name']:<32}" + " / ".join(f"{m:.2f}+-{s:.2f}" for m, s in zip(xyz.mean(0), xyz.std(0)))
              + "   " + " / ".join(f"{m:.3f}" for m in np.nanmean(ang, 0))
              + f"   ({len(accs)} seeds; thesis {'/'.join(f'{v:g}' for v in row['thesis_cm'])}, "
                f"Table {row['thesis_table']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
