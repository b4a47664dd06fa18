"""Studies from Python: `railtrack.sweep(study, client=None, out=None)`.

The same study files, cases, outputs and resume as `railtrack sweep`, run on local threads or,
with a `dask.distributed` client, on its workers:

    import railtrack
    railtrack.sweep("study.toml", out="out/study")              # all local cores

    from dask.distributed import Client
    railtrack.sweep("study.toml", client=Client("tcp://HOST:8786"), out="out/study")

or from a shell, against a running scheduler:

    python -m railtrack.sweep study.toml --scheduler tcp://HOST:8786 --out out/study [--resume]

With a cluster, this process reads the study and its scenario file once, sends their text to
the workers with each case, and writes every finished case's file itself as its result
arrives, atomically: the workers need the `railtrack` package, not the files, and a worker
that dies only delays its cases (the scheduler runs them again elsewhere). Each case's
numbers are those of `railtrack run` with the same overrides, bit for bit, wherever it runs.
"""

from __future__ import annotations

import json
import os
import sys
import time
import types
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

from .. import _native

__all__ = ["sweep", "StudyResult"]


class StudyResult(dict):
    """What a sweep did: `out`, `n_cases`, `ran`, `resumed`, `failures` ([(case_id, message)])
    and `wall_time_s`; `cases_csv` and `statistics_json` are the paths of the outputs."""

    def __getattr__(self, k):
        try:
            return self[k]
        except KeyError as e:
            raise AttributeError(k) from e


def _default_out(study: Union[str, os.PathLike]) -> Path:
    return Path("out") / Path(study).stem


def _run_cases(source_json: str, case_ids: List[int]):
    """Cases on a worker: per case `(True, record JSON)` or `(False, its error)` (module level,
    so Dask can ship it)."""
    return _native.study_run_cases(source_json, list(case_ids))


def _batches(ids: List[int], n_workers: int, batch: Optional[int]) -> List[List[int]]:
    """Cases per task: about four tasks per worker, at most 16 cases each, so the per-task cost
    of the scheduler is shared while every worker stays busy to the end."""
    if batch is None:
        batch = max(1, min(16, len(ids) // max(1, 4 * n_workers)))
    return [ids[i:i + batch] for i in range(0, len(ids), batch)]


def sweep(study: Union[str, os.PathLike], client=None, out: Optional[Union[str, os.PathLike]] = None,
          resume: bool = False, overrides: Optional[Sequence[str]] = None, workers: Optional[int] = None,
          plots: bool = True, progress: bool = False, batch: Optional[int] = None) -> StudyResult:
    """Runs a study file and writes `cases.csv`, `statistics.json` and the plots into `out`
    (default `out/<study name>`), as `railtrack sweep` does.

    - `client`: a `dask.distributed.Client`; without it the cases run on `workers` local threads
      (default: every core).
    - `resume`: keep the finished cases in `out` and run only the missing ones; without it a
      directory that holds cases is refused.
    - `overrides`: `KEY=VALUE` strings applied to every case after the study's `[set]` (as
      `--set`).
    - `batch`: cases per cluster task (default: about four tasks per worker, at most 16 cases
      each); results are written case by case either way.

    Raises `ValueError` for a bad study (the message names the key and what is allowed) and
    `RuntimeError` for an output directory that cannot be used.
    """
    source_json, n_cases, _fingerprint = _native.study_source(str(study), list(overrides or []))
    out = Path(out) if out is not None else _default_out(study)
    started = time.perf_counter()
    if client is None:
        n = workers if workers is not None else (os.cpu_count() or 1)
        ran, resumed, failures, _wall = _native.study_run_local(source_json, str(out), int(n), bool(resume))
    else:
        ran, resumed, failures = _run_on_cluster(client, source_json, n_cases, out, resume, progress, batch)
    finished = _native.study_finish(source_json, str(out), bool(plots))
    return StudyResult(
        out=str(out),
        n_cases=n_cases,
        finished=finished,
        ran=ran,
        resumed=resumed,
        failures=failures,
        wall_time_s=time.perf_counter() - started,
        cases_csv=str(out / "cases.csv"),
        statistics_json=str(out / "statistics.json"),
    )


def _run_on_cluster(client, source_json: str, n_cases: int, out: Path, resume: bool, progress: bool,
                    batch: Optional[int]):
    from dask.distributed import as_completed  # imported here: dask is needed only for a cluster

    pending: List[int] = _native.study_pending(source_json, str(out), bool(resume))
    resumed = n_cases - len(pending)
    n_workers = len(client.scheduler_info().get("workers", {})) or 1
    # The study's texts go to the cluster once; each task carries only its case indices.
    [src] = client.scatter([source_json], broadcast=True)
    tag = f"{os.getpid()}-{time.monotonic_ns()}"
    batches = _batches(pending, n_workers, batch)
    futures = {client.submit(_run_cases, src, ids, key=f"railtrack-cases-{ids[0]}-{tag}", pure=False): ids
               for ids in batches}
    ran, failures = 0, []
    done = resumed
    for fut in as_completed(list(futures)):
        ids = futures[fut]
        try:
            results = fut.result()
        except Exception as e:  # the task itself failed (not one case): its cases are reported
            failures.extend((i, str(e)) for i in ids)
            continue
        for i, (ok, text) in zip(ids, results):
            if not ok:  # a case's own error: reported, the study goes on
                failures.append((i, text))
                continue
            _native.study_write_case(source_json, str(out), text)
            ran += 1
            done += 1
        if progress:
            print(f"\r{done}/{n_cases} cases", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    failures.sort()
    return ran, resumed, failures


class _CallableModule(types.ModuleType):
    """`railtrack.sweep` is this module and the function at once: `railtrack.sweep(study)`."""

    def __call__(self, *args, **kwargs):
        return sweep(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
