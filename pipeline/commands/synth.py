"""Render a synthetic run folder with exact ground truth.

Writes run.toml (synthetic = true), onshore.mp4 and underwater.mp4 (mp4v,
1000 fps), accel.mcap, and truth/ (per-frame truth of both cameras, the entry
state, the true accelerometer peaks). Same scenario and seed give identical
files. Scenario `paper` renders the published run (entry state and Table 1).

`--look random` writes a clip of the tracking corpus instead: one camera (or
both), a look, a body and a motion drawn from the seed (seeds 0-999: tuning
range, >= 1000: evaluation range), truth with image-pixel columns.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from pipeline.synth.names import CODECS, FAMILIES, SCENARIOS

    parser.add_argument("out_dir", metavar="OUT_DIR", help="run folder to write")
    parser.add_argument("--scenario", default=None,
                        help="one of: " + ", ".join(f"{k} ({v})" for k, v in SCENARIOS.items())
                        + " (default paper)")
    parser.add_argument("--look", choices=("scenario", "random"), default="scenario",
                        help="scenario: the named scenario (default); random: a corpus clip "
                             "drawn from --seed (docs/tracking.md, Test corpus)")
    parser.add_argument("--family", default=None,
                        help="with --look random: one of " + ", ".join(FAMILIES)
                             + " (default: drawn from the seed)")
    parser.add_argument("--camera", choices=("underwater", "onshore", "both"),
                        default="underwater", help="with --look random: the camera(s) to render")
    parser.add_argument("--codec", choices=tuple(CODECS), default=None,
                        help="with --look random: video codec (default: drawn from the seed)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--accel-format", choices=("json", "ros2"), default="json",
                        help="accel.mcap encoding: JSON messages (default) or ROS 2 "
                             "sensor_msgs/msg/Imu")
    parser.add_argument("--small", action="store_true",
                        help="small run for tests: half-size images, 0.1 s of flight, "
                             "0.12 s under water")
    parser.add_argument("--scale", type=float, default=None,
                        help="image scale 0.1..1 (mm/px grows as 1/scale)")
    parser.add_argument("--onshore-s", type=float, default=None,
                        help="seconds of flight before entry in the on-shore video")
    parser.add_argument("--underwater-s", type=float, default=None,
                        help="seconds after entry in the under-water video")
    parser.add_argument("--videos-only", action="store_true",
                        help="render only the two videos into an existing run folder "
                             "written by this command, leaving its log, truth and "
                             "run.toml as they are (the shipped run's videos)")
    parser.add_argument("--camera-model", action="append", default=[], metavar="CAM[:K=V,...]",
                        help="film camera CAM (onshore or underwater) through a real lens: a "
                             "distorted, tilted pinhole (keys hfov, k1, k2, p1, p2 and yaw, "
                             "tilt, roll in degrees; defaults 65, -0.25, 0.08, 0, 0, 12, 5, "
                             "2), and write its calibration board images (calibration/CAM/) "
                             "for `waterentry calibrate`")
    parser.add_argument("--physics-truth", default=None, metavar="NAME=VALUE,...",
                        help="under water, the truth is the project's model with these named "
                             "coefficients (`waterentry fit --list`) from the scenario's entry "
                             "state, e.g. crossflow_cd=1.1,added_mass_scale=0.9")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    import sys
    import time

    from pipeline.errors import InputError
    from pipeline.synth.runfolder import write_run, write_videos
    from pipeline.synth.names import SCENARIOS
    from pipeline.synth.scenarios import make_scenario

    if args.look == "random":
        return _run_corpus(args)
    if args.family is not None or args.codec is not None:
        raise InputError("--family and --codec need --look random")
    args.scenario = "paper" if args.scenario is None else args.scenario
    if args.scenario not in SCENARIOS:
        raise InputError(f"--scenario: unknown scenario '{args.scenario}'; choose one of "
                         f"{', '.join(SCENARIOS)}")
    if not 0 <= args.seed < 2**63:
        raise InputError(f"--seed: must be a non-negative integer, got {args.seed}")
    scale, on_s, uw_s = args.scale, args.onshore_s, args.underwater_s
    if args.small:
        scale = 0.5 if scale is None else scale
        on_s = 0.1 if on_s is None else on_s
        uw_s = 0.12 if uw_s is None else uw_s
    scale = 1.0 if scale is None else scale
    if not 0.1 <= scale <= 1.0:
        raise InputError(f"--scale: must be between 0.1 and 1, got {scale:g}")
    if on_s is not None and not 0.02 <= on_s <= 0.4:
        raise InputError(f"--onshore-s: must be between 0.02 and 0.4 s, got {on_s:g}")
    if uw_s is not None and not 0.02 <= uw_s <= 0.2:
        raise InputError(f"--underwater-s: must be between 0.02 and 0.2 s, got {uw_s:g}")
    physics = None
    if args.physics_truth is not None:
        from pipeline.model.named import parse_assignments

        try:
            physics = parse_assignments(args.physics_truth)
        except ValueError as exc:
            raise InputError(f"--physics-truth: {exc}") from None
    t0 = time.perf_counter()
    try:
        sc = make_scenario(args.scenario, args.seed, scale=scale, onshore_s=on_s,
                           underwater_s=uw_s, physics_truth=physics)
    except ValueError as exc:
        raise InputError(f"--scenario {args.scenario}: {exc}") from None
    if args.camera_model:
        import dataclasses

        from pipeline.synth.rig import parse_rig, rig_for

        rigs = {}
        for spec in args.camera_model:
            try:
                cam, params = parse_rig(spec)
            except ValueError as exc:
                raise InputError(f"--camera-model {spec}: {exc}") from None
            if cam not in sc.cameras:
                raise InputError(f"--camera-model {spec}: no camera '{cam}' (onshore, underwater)")
            rigs[cam] = rig_for(sc.camera(cam), params)
        sc = dataclasses.replace(sc, rigs=rigs, options={**sc.options,
                                                          "camera_model": list(args.camera_model)})
    if args.videos_only:
        for line in write_videos(args.out_dir, sc, quiet=args.quiet):
            print(f"waterentry synth: warning: {line}", file=sys.stderr)
        if not args.quiet:
            print(f"waterentry synth: wrote the videos of {args.out_dir} in "
                  f"{time.perf_counter() - t0:.1f} s", file=sys.stderr)
        return 0
    files = write_run(args.out_dir, sc, accel_format=args.accel_format, quiet=args.quiet)
    total = sum(files.values())
    if not args.quiet:
        print(f"waterentry synth: wrote {len(files)} files, {total / 1e6:.2f} MB to "
              f"{args.out_dir} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


def _run_corpus(args) -> int:
    import sys
    import time

    from pipeline.errors import InputError
    from pipeline.synth.corpus import make_clip
    from pipeline.synth.corpus_run import write_corpus_run
    from pipeline.synth.names import FAMILIES

    if args.scenario is not None:
        raise InputError("--scenario cannot be combined with --look random")
    if args.physics_truth is not None:
        raise InputError("--physics-truth cannot be combined with --look random")
    if args.camera_model:
        raise InputError("--camera-model cannot be combined with --look random")
    for opt in ("scale", "onshore_s", "underwater_s"):
        if getattr(args, opt) is not None:
            raise InputError(f"--{opt.replace('_', '-')} cannot be combined with --look random")
    if args.accel_format != "json":
        raise InputError("--accel-format cannot be combined with --look random (no accel log)")
    if not 0 <= args.seed < 2**63:
        raise InputError(f"--seed: must be a non-negative integer, got {args.seed}")
    if args.family is not None and args.family not in FAMILIES:
        raise InputError(f"--family: unknown family '{args.family}'; choose one of "
                         f"{', '.join(FAMILIES)}")
    cams = ("underwater", "onshore") if args.camera == "both" else (args.camera,)
    t0 = time.perf_counter()
    try:
        clips = [make_clip(args.seed, args.family, cam, small=args.small, codec=args.codec)
                 for cam in cams]
    except ValueError as exc:
        raise InputError(f"--seed {args.seed}: {exc}") from None
    if len(clips) == 2 and clips[0].family != clips[1].family:
        clips[1] = make_clip(args.seed, clips[0].family, cams[1], small=args.small,
                             codec=args.codec)
    cmd = f"waterentry synth OUT_DIR --look random --seed {args.seed}"
    if args.family is not None:
        cmd += f" --family {args.family}"
    if args.camera != "underwater":
        cmd += f" --camera {args.camera}"
    if args.codec is not None:
        cmd += f" --codec {args.codec}"
    if args.small:
        cmd += " --small"
    files = write_corpus_run(args.out_dir, clips, cmd, quiet=args.quiet)
    if not args.quiet:
        print(f"waterentry synth: corpus clip seed {args.seed} ({clips[0].family}), wrote "
              f"{len(files)} files, {sum(files.values()) / 1e6:.2f} MB to {args.out_dir} in "
              f"{time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
