"""A long on-shore sequence measured in pieces, in parallel where the platform forks.

Each piece is measured by its own tracker that starts ``WARMUP`` frames
before it (those rows are measured again and dropped), so that every piece
starts with a running track. The pieces depend on the frame count only,
never on the machine, so the rows are the same however they run.
"""

from __future__ import annotations

from pipeline.vision.tracker import detect_frames

# Pieces run in parallel (forked worker processes) where the platform forks
# and has a second core, one after the other otherwise. An under-water frame
# costs ten times an on-shore one, so shorter sequences are split there, and
# its tracker needs more frames to start (a whole-frame search, two
# measurements for a velocity, three more to settle the orientation); the
# orientation of the whole track by its motion is decided once all pieces
# are measured (:func:`pipeline.vision.underwater_orient.orient_by_motion`).
CHUNK_MIN_FRAMES = {"air": 200, "water": 48}
CHUNKS = 2
WARMUP = {"air": 4, "water": 12}


def chunk_bounds(n: int, medium: str) -> list[tuple[int, int, int]]:
    """Pieces ``(warm, start, end)`` of a sequence of ``n`` frames (indices into it).

    Rows ``start:end`` of each piece are kept; rows ``warm:start`` only warm
    its tracker up. One piece below ``CHUNK_MIN_FRAMES`` of the medium.
    """
    key = "water" if medium == "water" else "air"
    if n < CHUNK_MIN_FRAMES[key]:
        return [(0, 0, n)]
    edges = [round(i * n / CHUNKS) for i in range(CHUNKS + 1)]
    return [(max(0, a - WARMUP[key]), a, b) for a, b in zip(edges[:-1], edges[1:])]


class _Counted:
    """A progress bar stand-in for a worker: counts frames into a shared integer."""

    def __init__(self, value):
        self.value = value

    def update(self, k: int = 1) -> None:
        with self.value.get_lock():
            self.value.value += k


class _Skip:
    """Pass progress on to ``bar`` after the first ``n`` frames (a piece's warm-up)."""

    def __init__(self, bar, n: int):
        self.bar = bar
        self.n = n

    def update(self, k: int = 1) -> None:
        if self.n > 0:
            used = min(self.n, k)
            self.n -= used
            k -= used
        if k and self.bar is not None:
            self.bar.update(k)


def _fork_context():
    """The multiprocessing 'fork' context when it can help here, else None."""
    import multiprocessing as mp
    import os

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    share = os.environ.get("WATERENTRY_CORES", "").strip()
    if share.isdigit():  # this process's share of the cores (a campaign's worker)
        cores = min(cores, int(share))
    if cores < 2 or "fork" not in mp.get_all_start_methods():
        return None
    return mp.get_context("fork")


def detect_pieces(frames, pieces, background, ctx, medium, progress):
    """Detections of every piece of :func:`chunk_bounds`, in frame order.

    The first piece is measured here; the others, where the platform forks,
    in worker processes at the same time (they see the frames without a
    copy), else here one after the other. The rows are the same either way.
    Under water the track-level rules are not yet applied (the caller
    applies them to the whole track).
    """
    def run(piece, prog):
        warm, start, end = piece
        dets = detect_frames(frames[warm:end], background, ctx, medium,
                             progress=_Skip(prog, start - warm), finish=False)
        return dets[start - warm:]

    mpc = _fork_context()
    if mpc is None:
        out = []
        for piece in pieces:
            out.extend(run(piece, progress))
        return out
    workers = []
    try:
        for piece in pieces[1:]:
            count = mpc.Value("l", 0)
            recv, send = mpc.Pipe(duplex=False)

            def work(piece=piece, send=send, count=count):
                try:
                    res = ("ok", run(piece, _Counted(count)))
                except BaseException as exc:  # handed to the parent
                    res = ("error", exc if isinstance(exc, Exception) else RuntimeError(repr(exc)))
                try:
                    send.send(res)
                except Exception as exc:  # an unpicklable error
                    send.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
                send.close()

            proc = mpc.Process(target=work, name="track-piece", daemon=True)
            proc.start()
            send.close()
            workers.append((proc, recv, count))
        shown = [0] * len(workers)

        class _Both:  # the parent's bar also shows the workers' frames
            def update(self, k: int = 1) -> None:
                extra = 0
                for i, (_, _, c) in enumerate(workers):
                    v = c.value
                    extra += v - shown[i]
                    shown[i] = v
                if progress is not None:
                    progress.update(k + extra)

        out = run(pieces[0], _Both())
        for i, (proc, recv, count) in enumerate(workers):
            while not recv.poll(0.1):
                if not proc.is_alive() and not recv.poll(0):
                    raise RuntimeError(f"a tracking worker died (exit code {proc.exitcode})")
                _Both().update(0)
            kind, res = recv.recv()
            if kind == "error":
                raise res
            out.extend(res)
        _Both().update(0)
        return out
    finally:
        for proc, recv, _ in workers:
            recv.close()
            if proc.is_alive():
                proc.terminate()
            proc.join()

