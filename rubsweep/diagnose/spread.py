"""A lone fit's independent simulations spread over the diagnosis' processes.

Where one fit runs by itself (a pair, a refit, the verdict's profile, a discovery's verification),
its starts' costs and each finite-difference Jacobian's columns are independent simulations: on
``jobs`` processes they run side by side instead of one after the other while the other
processes wait. Each simulation is a function of its point (and, for a Jacobian's column, of the
evaluation it perturbs, which travels with the residual function), so a fit gives the same
numbers spread or not; only the seconds change.

The residual function carries the whole diagnosis (the compared recording, its features, the
noise realisations: some MB), and joblib took 60-120 ms to hand that to a worker, as long as the
simulations it spread. So the large arrays go once per stage, as files the workers read and
keep, and each hand-over pickles the rest (the state of the moment: which plateaus are compared,
the orbits a Jacobian's columns start from) by reference to them. An array so shared is made
read-only here: changed in place, it would differ from the workers' copy, and this makes that a
loud error instead of a silent one.

:func:`spreading` opens the pool around a stage; :func:`evaluate` is what :mod:`.fit` calls. In a
worker process (fits side by side) nothing is spread: the processes are busy already.
"""

from __future__ import annotations

import io
import os
import pickle
import tempfile
import uuid
from contextlib import contextmanager

import numpy as np

MIN_POINTS = 2  # fewer simulations than this run here
SHARED_BYTES = 1 << 16  # arrays at least this large go as files, once per stage

_stage = None  # the stage being spread: its pool, folder and shared arrays, or None


class _Stage:
    def __init__(self, parallel, folder: str):
        self.parallel, self.folder = parallel, folder
        self.token = uuid.uuid4().hex
        # id -> (file, the array (kept alive, so that its id is not reused), whether it was writeable)
        self.shared: dict[int, tuple[str, np.ndarray, bool]] = {}

    def key(self, a: np.ndarray) -> str:
        got = self.shared.get(id(a))
        if got is None:
            path = os.path.join(self.folder, f"{len(self.shared)}.npy")
            np.save(path, a, allow_pickle=False)
            got = self.shared[id(a)] = (path, a, bool(a.flags.writeable))
            a.flags.writeable = False
        return got[0]

    def release(self) -> None:
        """The shared arrays as they were before the stage (writeable where they were)."""
        for _, a, writeable in self.shared.values():
            if writeable:
                a.flags.writeable = True

    def dumps(self, obj) -> bytes:
        import cloudpickle

        stage = self

        class Pickler(cloudpickle.CloudPickler):
            def persistent_id(self, o):
                if type(o) is np.ndarray and o.nbytes >= SHARED_BYTES and o.dtype != object and o.base is None:
                    return stage.key(o)
                return None

        buf = io.BytesIO()
        Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
        return buf.getvalue()


@contextmanager
def spreading(jobs: int):
    """Spread the lone fits run inside over ``jobs`` processes (joblib's reusable pool: the
    workers that fitted candidates side by side, numba caches warm). ``jobs`` < 2: nothing."""
    global _stage
    if jobs < 2 or _stage is not None:
        yield
        return
    from joblib import Parallel

    with tempfile.TemporaryDirectory(prefix="rubsweep-spread-") as folder, Parallel(n_jobs=jobs) as parallel:
        _stage = _Stage(parallel, folder)
        try:
            yield
        finally:
            _stage.release()
            _stage = None


_cache: dict = {"token": None, "arrays": {}}  # a worker's shared arrays, of one stage


def _loads(token: str, blob: bytes):
    if _cache["token"] != token:
        _cache["token"], _cache["arrays"] = token, {}
    arrays = _cache["arrays"]

    class Unpickler(pickle.Unpickler):
        def persistent_load(self, path):
            if path not in arrays:
                arrays[path] = np.load(path, allow_pickle=False)
            return arrays[path]

    return Unpickler(io.BytesIO(blob)).load()


def _run(token: str, blob: bytes, points):
    """The residual function in ``blob`` at ``points`` on a worker, and the simulations and kernel
    steps its simulator counted there."""
    fun, counter = _loads(token, blob)
    e0, s0 = (counter.evaluations, counter.kernel_steps) if counter is not None else (0, 0)
    out = [fun(u) for u in points]
    if counter is None:
        return out, 0, 0
    return out, counter.evaluations - e0, counter.kernel_steps - s0


def evaluate(fun, points: list[np.ndarray], counter=None) -> list[np.ndarray]:
    """``fun`` at every point, in order: spread over the pool where :func:`spreading` opened one.
    ``counter``: the simulator whose ``evaluations`` and ``kernel_steps`` count the simulations (a
    worker's copy counts them; they are added here, as if they had run here)."""
    if _stage is None or len(points) < MIN_POINTS:
        return [fun(u) for u in points]
    from joblib import delayed

    blob = _stage.dumps((fun, counter))
    chunks = [c for c in np.array_split(np.arange(len(points)), _stage.parallel.n_jobs) if len(c)]
    done = _stage.parallel(delayed(_run)(_stage.token, blob, [points[i] for i in c]) for c in chunks)
    out = []
    for values, evals, steps in done:
        out += values
        if counter is not None:
            counter.evaluations += int(evals)
            counter.kernel_steps += int(steps)
    return out
