"""Tracking on the corpus: render clips, track them as a user would, score them.

    python benchmarks/track_corpus.py --seeds 1000-1019 [--families normal,border]
        [--camera underwater] [--out DIR] [--small]

For every seed (and every family of ``--families``; without it the family is
drawn from the seed) the clip is rendered with ``waterentry synth OUT --look
random --seed N`` (kept in DIR/clips and reused when its command matches),
then tracked by the whole ``waterentry track VIDEO --run RUN.toml --camera CAM
--every 1`` process (a subprocess of the installed console script) and scored
against truth/<camera>.csv:

- ``full``: frames with the whole body in view (``full_view = 1``);
- ``ok_frac``: fraction of them with ``ok = 1``;
- ``head_rms_px``, ``tail_rms_px``, ``slope_rms_deg``: on the full-view frames
  the tracker measured (finite values);
- ``swaps``: measured frames whose head lies nearer the true tail than the true
  head; ``wrong_ok``: ``ok = 1`` frames with an end more than 3 px off;
- ``track_fps``: frames / wall time of the track process (start-up included),
  ``read_fps``: bare ``cv2.VideoCapture.read()`` of the same file, ``ratio``.

PASS per clip: head and tail RMS < 1 px, slope RMS < 0.3 deg, ok on >= 98 %
of the full-view frames, no swap, no wrong ok = 1. Seeds 0-999 are the tuning
range, seeds >= 1000 the evaluation range that no tuning looks at. Not a
``bench_*`` file: ``make bench`` does not run it. The table is also written to
DIR/corpus_table.csv and DIR/corpus_table.json.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

TARGETS = dict(head_rms_px=1.0, tail_rms_px=1.0, slope_rms_deg=0.3, ok_frac=0.98)
WRONG_OK_PX = 3.0


def parse_seeds(text: str) -> list[int]:
    """'1000-1019,1040' -> [1000, ..., 1019, 1040]."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            a, b = part.split("-", 1)
            lo, hi = int(a), int(b)
            if hi < lo:
                raise ValueError(f"empty seed range {part!r}")
            out.extend(range(lo, hi + 1))
        else:
            out.append(int(part))
    if not out:
        raise ValueError("no seeds given")
    return out


def _tool(name: str) -> str:
    exe = Path(sys.executable).parent / name
    found = str(exe) if exe.exists() else shutil.which(name)
    if not found:
        raise SystemExit(f"track_corpus: the console script '{name}' is not installed")
    return found


def render(seed: int, family: str | None, camera: str, root: Path, small: bool) -> Path:
    """The clip's run folder, rendered unless a folder of the same command exists."""
    name = f"seed{seed}-{family or 'drawn'}-{camera}{'-small' if small else ''}"
    folder = root / "clips" / name
    args = ["--look", "random", "--seed", str(seed)]
    if family:
        args += ["--family", family]
    if camera != "underwater":
        args += ["--camera", camera]
    if small:
        args.append("--small")
    info = folder / "truth" / "clip.json"
    want = " ".join(["waterentry synth OUT_DIR", *args])   # as truth/clip.json records it
    if info.exists():
        try:
            if json.loads(info.read_text())["command"] == want:
                return folder
        except (KeyError, ValueError):
            pass
        shutil.rmtree(folder)
    r = subprocess.run([_tool("waterentry"), "synth", str(folder), *args, "--quiet"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"track_corpus: synth seed {seed} failed: {r.stderr.strip()}")
    return folder


def read_fps(video: Path) -> float:
    import cv2

    cap = cv2.VideoCapture(str(video))
    n = 0
    t0 = time.perf_counter()
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    dt = time.perf_counter() - t0
    cap.release()
    return n / dt if dt > 0 else float("nan")


def score(track, truth) -> dict:
    """The corpus metrics of one tracked clip (see the module docstring)."""
    T = truth.set_index("frame").loc[track["frame"]].reset_index()
    eh = np.hypot(track.head_u_px - T.head_u_px, track.head_v_px - T.head_v_px).to_numpy()
    et = np.hypot(track.tail_u_px - T.tail_u_px, track.tail_v_px - T.tail_v_px).to_numpy()
    es = (track.slope_deg - T.slope_deg).to_numpy()
    sw = np.hypot(track.head_u_px - T.tail_u_px, track.head_v_px - T.tail_v_px).to_numpy()
    meas = np.isfinite(eh) & np.isfinite(et)
    full = T.full_view.to_numpy() == 1
    ok = track.ok.to_numpy() == 1
    fm = full & meas

    def rms(x):
        return float(np.sqrt(np.mean(x[fm] ** 2))) if fm.any() else float("nan")

    return dict(frames=int(len(track)), full=int(full.sum()),
                ok_frac=float(ok[full].mean()) if full.any() else float("nan"),
                measured_full=int(fm.sum()),
                head_rms_px=rms(eh), tail_rms_px=rms(et), slope_rms_deg=rms(es),
                swaps=int(np.sum(meas & (sw < eh))),
                wrong_ok=int(np.sum(ok & meas & ((eh > WRONG_OK_PX) | (et > WRONG_OK_PX)))))


def passes(m: dict) -> bool:
    if m["full"] == 0:
        return False
    return bool(m["head_rms_px"] < TARGETS["head_rms_px"]
                and m["tail_rms_px"] < TARGETS["tail_rms_px"]
                and m["slope_rms_deg"] < TARGETS["slope_rms_deg"]
                and m["ok_frac"] >= TARGETS["ok_frac"] and m["swaps"] == 0
                and m["wrong_ok"] == 0)


def run_clip(folder: Path, camera: str) -> dict:
    import pandas as pd

    info = json.loads((folder / "truth" / "clip.json").read_text())["clips"][camera]
    video = folder / info["video"]
    out = folder / "track.csv"
    t0 = time.perf_counter()
    r = subprocess.run([_tool("waterentry"), "track", str(video), "--run", str(folder / "run.toml"),
                        "--camera", camera, "--every", "1", "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    row = dict(seed=info["seed"], family=info["family"], camera=camera, codec=info["codec"],
               size=f"{info['width']}x{info['height']}", look=info["look"]["polarity"],
               bubbles=round(float(info["look"]["bubble_density"]), 2))
    truth = pd.read_csv(folder / "truth" / f"{camera}.csv")
    if r.returncode != 0:
        row.update(frames=len(truth), full=int((truth.full_view == 1).sum()), ok_frac=0.0,
                   measured_full=0, head_rms_px=float("nan"), tail_rms_px=float("nan"),
                   slope_rms_deg=float("nan"), swaps=0, wrong_ok=0,
                   error=r.stderr.strip().splitlines()[-1] if r.stderr.strip() else "failed")
    else:
        row.update(score(pd.read_csv(out), truth), error="")
    row["track_fps"] = row["frames"] / wall
    row["read_fps"] = read_fps(video)
    row["ratio"] = row["track_fps"] / row["read_fps"]
    row["pass"] = passes(row)
    return row


def _fmt(r: dict) -> str:
    def f(x, d=2):
        return "   nan" if not np.isfinite(x) else f"{x:6.{d}f}"
    return (f"{r['seed']:>5} {r['family']:<9} {r['codec']:<5} {r['look']:<6} {r['bubbles']:>4} "
            f"{r['full']:>4} {100 * r['ok_frac']:6.1f} {f(r['head_rms_px'])} {f(r['tail_rms_px'])} "
            f"{f(r['slope_rms_deg'], 3)} {r['swaps']:>5} {r['wrong_ok']:>5} "
            f"{r['track_fps']:7.1f} {r['read_fps']:7.1f} {r['ratio']:5.2f}  "
            f"{'PASS' if r['pass'] else 'FAIL'}{'  ' + r['error'] if r['error'] else ''}")


HEAD = ("seed  family    codec look   bub  full  ok[%]  headpx tailpx slope_d swaps wrong "
        "trk_fps rd_fps ratio")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1000-1019", help="e.g. 1000-1019 or 1000,1003")
    ap.add_argument("--families", default=None, help="comma list (default: drawn per seed)")
    ap.add_argument("--camera", default="underwater", choices=("underwater", "onshore"))
    ap.add_argument("--out", default="reports/corpus", help="clip cache and tables")
    ap.add_argument("--small", action="store_true", help="small clips (quick look)")
    args = ap.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        print(f"track_corpus: --seeds: {exc}", file=sys.stderr)
        return 2
    from pipeline.synth.names import FAMILIES

    fams = [None] if not args.families else [f.strip() for f in args.families.split(",")]
    for f in fams:
        if f is not None and f not in FAMILIES:
            print(f"track_corpus: --families: unknown family '{f}'", file=sys.stderr)
            return 2
    root = Path(args.out)
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    print(HEAD)
    for seed in seeds:
        for fam in fams:
            folder = render(seed, fam, args.camera, root, args.small)
            row = run_clip(folder, args.camera)
            rows.append(row)
            print(_fmt(row), flush=True)
    print("\nper family (worst clip: lowest ok fraction, then largest end RMS)")
    print(f"{'family':<9} clips pass  full ok[%]  worst")
    summary = {}
    for fam in FAMILIES:
        rs = [r for r in rows if r["family"] == fam]
        if not rs:
            continue
        worst = min(rs, key=lambda r: (r["ok_frac"] if np.isfinite(r["ok_frac"]) else -1.0,
                                       -np.nan_to_num(max(r["head_rms_px"], r["tail_rms_px"]),
                                                      nan=1e9)))
        full = sum(r["full"] for r in rs)
        okn = sum(r["ok_frac"] * r["full"] for r in rs if r["full"])
        summary[fam] = dict(clips=len(rs), passed=sum(r["pass"] for r in rs), full=full,
                            ok_frac=okn / full if full else float("nan"), worst_seed=worst["seed"])
        print(f"{fam:<9} {len(rs):>5} {summary[fam]['passed']:>4} {full:>5} "
              f"{100 * summary[fam]['ok_frac']:6.1f}  {_fmt(worst)}")
    n_pass = sum(r["pass"] for r in rows)
    print(f"\n{n_pass} of {len(rows)} clips PASS")
    import pandas as pd

    pd.DataFrame(rows).to_csv(root / "corpus_table.csv", index=False, float_format="%.6g")

    def clean(x):
        return None if isinstance(x, float) and not np.isfinite(x) else x

    (root / "corpus_table.json").write_text(json.dumps(
        dict(seeds=args.seeds, camera=args.camera, targets=TARGETS, wrong_ok_px=WRONG_OK_PX,
             clips=[{k: clean(v) for k, v in r.items()} for r in rows],
             families={k: {a: clean(b) for a, b in v.items()} for k, v in summary.items()}),
        indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
