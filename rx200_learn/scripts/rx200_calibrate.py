"""rx200-calibrate: the paper's Calibrate button. Detect the board's AprilTags, solve the camera pose with
solvePnP, compute the homography that rectifies the board, print the result and save it.

    rx200-calibrate --backend=sim --output_dir=outputs/calibration [--intrinsics=checkerboard] [--seed=0]
    rx200-calibrate --backend=real [--camera=SERIAL_OR_NAME]     # the L515, with the device's own intrinsics

The work is done in ``rx200_learn.calibrate``.
"""

from __future__ import annotations

import sys

from rx200_learn.calibrate import CalibrateConfig, run
from rx200_learn.errors import CalibrationError, RX200Error, parse_config


def main(argv=None) -> int:
    cfg = parse_config("rx200-calibrate", CalibrateConfig, argv)
    try:
        r = run(cfg)
    except (CalibrationError, RX200Error) as exc:
        print(f"rx200-calibrate: {exc}", file=sys.stderr)
        return 2
    print(f"tags {r['tag_family']} {r['tags']}: reprojection rms {r['reprojection_rms_px']:.3f} px, "
          f"max {r['reprojection_max_px']:.3f} px")
    p = r["camera_position_mm"]
    print(f"camera at ({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) mm, tilted {r['camera_tilt_deg']:.2f} deg")
    print("world -> camera:")
    for row in r["world_to_camera"]:
        print("   " + "  ".join(f"{v:10.4f}" for v in row))
    if "sim_truth_error" in r:
        e = r["sim_truth_error"]
        print(f"against the simulator's truth: {e['position_mm']:.2f} mm, {e['rotation_deg']:.3f} deg")
    print(f"saved {r['file']} (+ tags.png, rectified.png)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
