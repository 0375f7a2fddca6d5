"""``fgloc camera import FILE --out camera.yaml`` and ``fgloc camera export camera.yaml
--format ros|opencv|kalibr --out FILE``: camera.yaml from and to ROS camera_info (both
layouts), OpenCV FileStorage (the keys OpenCV's calibration samples write) and Kalibr
camchains (pinhole-radtan, pinhole-equidistant; T_cam_imu is the mounting, timeshift_cam_imu
the flight.yaml time_offset)."""
from __future__ import annotations

import argparse
from pathlib import Path

from fgloc.cli import finite_float, status

_FORMATS = ("ros", "opencv", "kalibr")


def register(subparsers) -> None:
    p = subparsers.add_parser("camera", help="camera.yaml from / to ROS, OpenCV and Kalibr calibration files",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="camera_command", metavar="ACTION")
    im = sub.add_parser("import", help="another tool's calibration file -> camera.yaml")
    im.add_argument("file", type=Path, help="ROS camera_info YAML, OpenCV FileStorage (YAML/XML) or Kalibr camchain")
    im.add_argument("--out", type=Path, required=True, help="camera.yaml to write")
    im.add_argument("--format", choices=_FORMATS, default=None, help="the file's format (default: recognised)")
    im.add_argument("--mounting", type=Path, default=None,
                    help="camera.yaml whose R_body_camera / t_body_camera to use (default: the file's, else the thesis's)")
    im.add_argument("--kalibr-camera", default="cam0", help="which camera of a camchain (default cam0)")
    im.add_argument("--imu-frame", choices=("frd", "flu"), default="flu",
                    help="axes of Kalibr's IMU frame (default flu: ROS REP-103, x forward, y left, z up; "
                         "frd: an autopilot's own body frame)")
    im.set_defaults(func=run_import)
    ex = sub.add_parser("export", help="camera.yaml -> another tool's calibration file")
    ex.add_argument("camera", type=Path, help="camera.yaml")
    ex.add_argument("--format", choices=_FORMATS, required=True)
    ex.add_argument("--out", type=Path, required=True, help="file to write")
    ex.add_argument("--time-offset", type=finite_float("--time-offset"), default=0.0,
                    help="Kalibr timeshift_cam_imu to write, s (default 0)")
    ex.add_argument("--imu-frame", choices=("frd", "flu"), default="flu",
                    help="axes of Kalibr's IMU frame (default flu: ROS REP-103; frd: an autopilot's)")
    ex.set_defaults(func=run_export)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_import(args) -> int:
    from fgloc.camera_formats import import_camera, look_direction
    from fgloc.flight import read_camera, write_camera

    mounting = read_camera(args.mounting) if args.mounting else None
    res = import_camera(args.file, args.format, mounting, args.kalibr_camera, args.imu_frame)
    write_camera(res.camera, args.out)
    cam = res.camera
    print(f"{args.file} -> {args.out}: {cam.image_size[0]}x{cam.image_size[1]}, {cam.distortion_model}, "
          f"fx {cam.K[0, 0]:.3f} fy {cam.K[1, 1]:.3f}")
    for line in res.notes:
        print(f"  {line}")
    axis, down = look_direction(cam)
    print(f"  camera looks along [{axis[0]:+.3f}, {axis[1]:+.3f}, {axis[2]:+.3f}] in the body (FLU), "
          f"{down:.1f} deg from straight down")
    if axis[2] > 0:
        status(f"camera import: warning: {args.out}: the camera looks up ({down:.1f} deg from straight down)"
               + (f"; was the IMU frame {'FRD' if args.imu_frame == 'flu' else 'FLU'}? (--imu-frame "
                  f"{'frd' if args.imu_frame == 'flu' else 'flu'})" if res.has_mounting and args.mounting is None
                  else ""))
    if res.time_offset is not None:
        print(f"  timeshift_cam_imu {res.time_offset:.6f} s means flight.yaml time_offset: {res.time_offset!r}")
    return 0


def run_export(args) -> int:
    from fgloc.camera_formats import export_camera
    from fgloc.errors import FglocError
    from fgloc.flight import read_camera

    cam = read_camera(args.camera)
    try:
        export_camera(cam, args.format, args.out, args.time_offset, args.imu_frame)
    except ValueError as exc:
        raise FglocError(f"{args.camera}: cannot be written as {args.format}: {exc}") from None
    print(f"{args.camera} -> {args.out} ({args.format})")
    return 0
