"""The fast routes of the tracker give the results of the plain ones.

* Grey frames from the decoder's luma plane (``pipeline.vision.video``):
  oracle is OpenCV's BGR -> grey conversion of the same file
  (``cv2.cvtColor``); tolerance ``LUMA_RMS_MAX`` (0.1 grey level RMS, the
  acceptance of the route) and at most 1 grey level per pixel (the rounding
  of the decoder's own YUV -> BGR conversion).
* Where the check fails (a colour video, whose grey image depends on the
  chroma too, or a reader whose raw frame is refused) the frames are the
  plain conversion, exactly.
* The numerical shortcuts of the measurement (medians by partition, the
  running median, the background's quantiles): oracle NumPy / SciPy and a
  plain re-statement of the background algorithm; equality is exact.
"""

from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest

from pipeline.vision import video as V
from pipeline.vision.background import median1d, median_background
from pipeline.vision.fitting import median_axis0, running_median

H, W = 66, 98   # not a multiple of 16: the decoder's planes are padded


def _grey_frames(n=6, seed=0):
    rng = np.random.default_rng(seed)
    u = np.arange(W)[None, :]
    v = np.arange(H)[:, None]
    out = []
    for k in range(n):
        g = 110 + 60 * np.sin(u / 7.0 + 0.4 * k) * np.cos(v / 11.0) + rng.normal(0, 3, (H, W))
        out.append(np.clip(g + 0.5, 0, 255).astype(np.uint8))
    return out


def _write(path, frames_bgr, fourcc="mp4v"):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, (W, H))
    assert w.isOpened()
    for f in frames_bgr:
        w.write(f)
    w.release()


def _plain_grey(path):
    """Oracle: every frame decoded to BGR and converted by OpenCV."""
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        out.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    cap.release()
    return out


@pytest.fixture()
def grey_video(tmp_path):
    p = tmp_path / "grey.mp4"
    _write(p, [cv2.cvtColor(g, cv2.COLOR_GRAY2BGR) for g in _grey_frames()])
    return p


def test_grey_mp4v_takes_the_luma_route_and_gives_the_grey_levels(grey_video, capfd):
    ref = _plain_grey(grey_video)
    reader = V.FrameReader(grey_video, lambda k: True)
    got = list(reader)
    assert reader.luma is not None            # the route was verified and taken
    assert 1.1 < reader.luma.slope < 1.25     # limited range: 255 / 219 = 1.164
    assert [k for k, _ in got] == list(range(len(ref))) and reader.decoded == len(ref)
    for (_, g), r in zip(got, ref):
        assert g.shape == r.shape and g.dtype == np.uint8
        d = g.astype(float) - r
        assert np.sqrt(np.mean(d ** 2)) < V.LUMA_RMS_MAX
        assert np.abs(d).max() <= 1
    # OpenCV's note about the raw YUV frame does not reach the user
    assert "unsupported picture format" not in capfd.readouterr().err


@pytest.mark.parametrize("kind", ["noise", "patches"])
def test_conversion_route_when_the_luma_is_not_the_grey_image(tmp_path, kind):
    # noise: random saturated colours, chroma subsampling and the clipping of
    # the YUV -> RGB conversion make the grey image no function of the luma;
    # patches: plain colour areas, the grey image follows the luma only to
    # the rounding of the colour conversion (about 0.25 grey levels RMS)
    rng = np.random.default_rng(1)
    if kind == "noise":
        frames = [rng.integers(0, 256, (H, W, 3), dtype=np.uint8) for _ in range(4)]
    else:
        img = np.zeros((H, W, 3), np.uint8)
        img[:, :32], img[:, 32:64], img[:, 64:] = (0, 0, 255), (255, 0, 0), (0, 255, 0)
        img[20:40, 40:60] = (255, 255, 255)
        frames = [img] * 4
    p = tmp_path / "colour.mp4"
    _write(p, frames)
    assert V.luma_map(p) is None
    reader = V.FrameReader(p, lambda k: True)
    got = [g for _, g in reader]
    assert reader.luma is None
    ref = _plain_grey(p)
    assert len(got) == len(ref)
    assert all(np.array_equal(a, b) for a, b in zip(got, ref))


def test_conversion_route_when_the_raw_frame_is_refused(grey_video, monkeypatch):
    monkeypatch.setattr(V, "fit_luma_map", lambda y, grey: None)
    reader = V.FrameReader(grey_video, lambda k: k % 2 == 0)
    got = list(reader)
    assert reader.luma is None
    ref = _plain_grey(grey_video)
    assert [k for k, _ in got] == list(range(0, len(ref), 2))
    assert all(np.array_equal(g, ref[k]) for k, g in got)


def test_fit_luma_map_accepts_a_map_and_refuses_the_rest():
    rng = np.random.default_rng(2)
    y = rng.integers(16, 236, (80, 120), dtype=np.uint8)
    grey = np.clip(np.round(255.0 / 219.0 * (y.astype(float) - 16)), 0, 255).astype(np.uint8)
    m = V.fit_luma_map(y, grey)
    assert m is not None and abs(m.slope - 255 / 219) < 2e-3 and m.rms == 0.0
    assert np.array_equal(m.apply(y), grey)
    out = np.empty_like(y)
    assert m.apply(y, out) is out or np.array_equal(out, grey)
    # grey not a function of the luma (a second, independent channel mixed in)
    other = rng.integers(0, 256, y.shape).astype(float)
    mixed = np.clip(0.6 * grey + 0.4 * other, 0, 255).astype(np.uint8)
    assert V.fit_luma_map(y, mixed) is None
    # an insane slope (inverted image) and mismatched shapes are refused
    assert V.fit_luma_map(y, (255 - grey).astype(np.uint8)) is None
    assert V.fit_luma_map(y, grey[:-1]) is None
    assert V.fit_luma_map(y[None], grey[None]) is None
    # 1 % of the pixels far off, or all of them by rounding noise: refused
    bad = grey.copy()
    bad.flat[::100] ^= 0x80
    assert V.fit_luma_map(y, bad) is None
    jitter = np.clip(grey + rng.integers(-1, 2, grey.shape), 0, 255).astype(np.uint8)
    assert V.fit_luma_map(y, jitter) is None


def test_reader_stops_its_decoding_thread_when_left_early(grey_video):
    before = threading.active_count()
    img = V.read_frame(grey_video, 2, gray=True)
    assert np.array_equal(img, _plain_grey(grey_video)[2])
    for _ in V.FrameReader(grey_video, lambda k: True):
        break
    assert threading.active_count() == before
    assert V.count_frames(grey_video) == 6


def test_kept_frames_go_into_the_given_arrays(grey_video):
    block = np.zeros((6, H, W), np.uint8)
    got = list(V.FrameReader(grey_video, lambda k: True, out=lambda k: block[k]))
    assert all(np.shares_memory(g, block) for _, g in got)
    assert all(np.array_equal(block[k], g) for k, g in got)


def test_medians_by_partition_equal_numpy_and_scipy():
    from scipy.ndimage import median_filter

    rng = np.random.default_rng(3)
    for n in (1, 2, 5, 6, 31, 1024, 1025):
        for _ in range(20):
            x = rng.normal(0, 3, n).astype(np.float32)
            if n > 2:
                x[: n // 3] = np.round(x[: n // 3])   # ties
            assert median1d(x) == np.median(x)
    for shape in ((1, 7), (2, 9), (27, 40), (28, 40)):
        X = np.round(rng.normal(0, 3, shape), 1).astype(np.float32)
        assert np.array_equal(median_axis0(X), np.median(X, axis=0))
    for n in (10, 14, 15, 16, 200):
        x = np.round(rng.normal(0, 2, n), 1).astype(np.float32)
        assert np.array_equal(running_median(x, 15), median_filter(x, size=15, mode="nearest"))


def _background_plain(frames, max_frames=31):
    """The background algorithm stated plainly (sorting every pixel)."""
    idx = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round()
                    .astype(int))
    stack = np.stack([frames[i] for i in idx]).reshape(len(idx), -1)
    n = stack.shape[0]
    h, w = frames[0].shape
    rng_ = stack.max(axis=0).astype(np.int16) - stack.min(axis=0)
    moving = rng_ > 1.5 * float(np.median(rng_[::97])) + 2.0
    srt = np.sort(stack, axis=0).astype(np.float32)
    mean = stack.mean(axis=0, dtype=np.float32)
    q = [int(round(x)) for x in np.array([0.1, 0.25, 0.5, 0.75, 0.9]) * (n - 1)]
    cand = np.stack([np.where(moving, srt[j], mean) for j in q]).reshape(5, h, w)
    sig = max(float(np.median(cand[3] - cand[1])) / 1.35, 0.5)
    agree = ((cand[4] - cand[0]) <= 4.0 * sig).astype(np.float32)
    if agree.mean() > 0.97 or n < 5:
        return cand[2]
    f = max(1, int(min(h, w) // 128))
    sm = cv2.resize(cand[2] * agree, (w // f, h // f), interpolation=cv2.INTER_AREA)
    sa = cv2.resize(agree, (w // f, h // f), interpolation=cv2.INTER_AREA)
    sigma_px = max(3.0, 16.0 / f * (min(h, w) / 512.0))
    num = cv2.GaussianBlur(sm, (0, 0), sigma_px)
    den = cv2.GaussianBlur(sa, (0, 0), sigma_px)
    for _ in range(4):
        hole = den < 1e-3
        if not hole.any():
            break
        num = np.where(hole, cv2.GaussianBlur(num, (0, 0), 4 * sigma_px), num)
        den = np.where(hole, cv2.GaussianBlur(den, (0, 0), 4 * sigma_px), den)
    smooth = cv2.resize(num / np.maximum(den, 1e-6), (w, h), interpolation=cv2.INTER_LINEAR)
    pick = np.argmin(np.abs(cand - smooth[None]), axis=0)
    out = np.take_along_axis(cand, pick[None], axis=0)[0]
    return np.where(agree > 0, cand[2], out).astype(np.float32)


@pytest.mark.parametrize("n", [3, 12, 40])
def test_background_equals_the_plain_algorithm(n):
    # a dark bar sliding along itself over a textured scene: its path is
    # covered in most frames, which exercises the nearest-quantile pick
    rng = np.random.default_rng(4)
    h, w = 150, 260
    v, u = np.mgrid[0:h, 0:w]
    scene = 140 + 30 * np.sin(u / 23.0) * np.cos(v / 17.0)
    frames = []
    for k in range(n):
        img = scene + rng.normal(0, 2, (h, w))
        u0 = 20 + (90 * k) // n
        img[60:80, u0:u0 + 150] = 50 + rng.normal(0, 2, (20, 150))
        frames.append(np.clip(img + 0.5, 0, 255).astype(np.uint8))
    got = median_background(frames)
    assert got.dtype == np.float32
    assert np.array_equal(got, _background_plain(frames))
    if n >= 12:   # the covered path took the quantile nearest the scene, not the median
        med = np.median(np.stack(frames), axis=0)
        assert np.count_nonzero(np.abs(got - med) > 20) > 500
