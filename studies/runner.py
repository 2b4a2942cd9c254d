"""Run a planned study: one Dask task per shear test, a disk cache per run, resumable.

``run_study(plan, cache_dir=...)`` executes every :class:`studies.study.RunSpec` of a plan that
is not in the cache yet:

* ``scheduler="local"`` (default): a ``distributed.LocalCluster`` of worker *processes* with one
  thread each (``workers`` of them, default the machine's cores) and ``NUMBA_NUM_THREADS=1`` in
  the workers (a shear test is one serial DEM loop; several Numba threads per worker only fight
  over the cores);
* ``scheduler="tcp://host:port"``: an existing dask.distributed cluster (the workers need
  jointlab installed; results travel back to this process, which writes the cache);
* ``scheduler="synchronous"``: no cluster, runs one after another in this process (tests,
  debugging).

Each finished run is written at once to ``cache_dir/run-<key>.nc`` (atomically), so a study
interrupted at any point resumes where it stopped. A run that raises is recorded as failed
(``{"status": "failed", "error": "Type: message"}``) and does not stop the others; failures
are not cached, so re-running a study retries them. A progress bar goes to stderr.
"""
from __future__ import annotations

import importlib.util
import os
import sys
import time
import traceback
from pathlib import Path

import xarray as xr

from . import study as _study

__all__ = ["run_study", "cache_path", "load_cached", "Progress"]


def cache_path(cache_dir, spec) -> Path:
    """The cache file of one run: ``cache_dir/run-<spec.key>.nc``."""
    return Path(cache_dir) / f"run-{spec.key}.nc"


def load_cached(cache_dir, spec):
    """The cached Dataset of a run (loaded into memory), or None."""
    path = cache_path(cache_dir, spec)
    if not path.is_file():
        return None
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def _write_cache(cache_dir, spec, ds) -> None:
    from profiles.atomic import atomic_path

    with atomic_path(cache_path(cache_dir, spec)) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")


def _execute(spec):
    """Run one spec; never raises an ``Exception`` (a failure comes back as a dict)."""
    try:
        return _study.run_one(spec)
    except Exception as error:  # recorded in the Dataset; BaseException (interrupts) propagates
        text = f"{type(error).__name__}: {error}".strip().replace("\n", " ")
        return {"status": "failed", "error": text, "traceback": traceback.format_exc(limit=8)}


def _worker_setup() -> None:
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        import numba

        numba.set_num_threads(1)
    except Exception:  # pragma: no cover - numba without threading layer
        pass


class Progress:
    """A one-line progress bar on a stream (stderr by default); silent when disabled."""

    def __init__(self, total, *, enabled=True, stream=None, label="study"):
        self.total = int(total)
        self.enabled = bool(enabled)
        self.stream = sys.stderr if stream is None else stream
        self.label = label
        self.start = time.perf_counter()
        self.done = self.failed = self.cached = 0

    def update(self, *, failed=False, cached=False, note=""):
        self.done += 1
        self.failed += int(failed)
        self.cached += int(cached)
        self.show(note)

    def show(self, note=""):
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / self.total) if self.total else width
        elapsed = time.perf_counter() - self.start
        text = (f"\r{self.label}: [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs"
                f" ({self.cached} cached, {self.failed} failed) {elapsed:6.0f} s {note}")
        self.stream.write(text[:160].ljust(100))
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def run_study(plan, *, cache_dir, scheduler="local", workers=None, progress=True, stream=None) -> dict:
    """Execute the runs of a plan that are not cached yet.

    Parameters
    ----------
    plan : StudyPlan or sequence of RunSpec
    cache_dir : path-like
        Folder of the per-run cache (created if missing).
    scheduler : {"local", "synchronous"} or str
        ``"local"``: a new LocalCluster; ``"synchronous"``: in this process; else the
        address of an existing dask.distributed scheduler.
    workers : int, optional
        Worker processes of the LocalCluster (default ``os.cpu_count()``).
    progress : bool
        Progress bar on stderr.

    Returns
    -------
    dict
        ``spec.key`` -> Dataset (ok) or ``{"status": "failed", "error": ...}``, for every run.
    """
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    specs = list(plan)
    unique = {}
    for spec in specs:
        unique.setdefault(spec.key, spec)
    bar = Progress(len(unique), enabled=progress, stream=stream)
    results, todo = {}, []
    for key, spec in unique.items():
        cached = load_cached(cache_dir, spec)
        if cached is not None:
            results[key] = cached
            bar.update(cached=True)
        else:
            todo.append(spec)
    bar.show()

    def finish(spec, result):
        failed = isinstance(result, dict)
        if not failed:
            _write_cache(cache_dir, spec, result)
        results[spec.key] = result
        bar.update(failed=failed, note="" if not failed else f"failed: {spec.label()}")

    try:
        if not todo:
            return results
        if scheduler in (None, "local") and importlib.util.find_spec("distributed") is None:
            # without the [dask] extra a local study still runs, one run after another
            if progress:
                (sys.stderr if stream is None else stream).write(
                    "\nstudy: dask.distributed is not installed (pip install jointlab[dask]); running the runs "
                    "one after another in this process\n")
            scheduler = "synchronous"
        if scheduler == "synchronous":
            for spec in todo:
                finish(spec, _execute(spec))
            return results
        _run_distributed(todo, scheduler, workers, finish)
        return results
    finally:
        bar.close()


def _run_distributed(todo, scheduler, workers, finish) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - the [dask] extra is missing
        raise ImportError("dask.distributed is needed for scheduler != 'synchronous': pip install jointlab[dask]")
    cluster = None
    if scheduler in (None, "local"):
        count = int(workers or os.cpu_count() or 1)
        if count < 1:
            from dem.errors import DEMInputError

            raise DEMInputError(f"workers: expected an integer >= 1, found {workers!r}")
        # the environment of the worker processes is inherited at start: one Numba thread each
        previous = os.environ.get("NUMBA_NUM_THREADS")
        os.environ["NUMBA_NUM_THREADS"] = "1"
        try:
            cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True, dashboard_address=None,
                                   env={"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                                        "OPENBLAS_NUM_THREADS": "1"})
        finally:
            if previous is None:
                os.environ.pop("NUMBA_NUM_THREADS", None)
            else:
                os.environ["NUMBA_NUM_THREADS"] = previous
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="15s")
        except (OSError, ValueError, TypeError) as error:  # refused, timed out, malformed address
            from dem.errors import DEMInputError

            raise DEMInputError(f"scheduler: cannot connect to {scheduler!r}: {type(error).__name__}: "
                                f"{error}".replace("\n", " ")) from None
    try:
        client.run(_worker_setup)
        futures = {}
        for spec in todo:
            future = client.submit(_execute, spec, key=f"jointlab-run-{spec.key}", pure=False)
            futures[future] = spec
        for future in as_completed(futures):
            spec = futures[future]
            try:
                result = future.result()
            except Exception as error:  # the worker died or the task could not run
                result = {"status": "failed", "error": f"{type(error).__name__}: {error}".replace("\n", " ")}
            finish(spec, result)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
