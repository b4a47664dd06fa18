"""Settlement from Python: `railtrack.settle(settle_file, client=None, out=None)`.

The same settle files, loop, outputs and resume as `railtrack settle`, with the trains of each
cycle run on local threads or, with a `dask.distributed` client, on its workers:

    import railtrack
    railtrack.settle("examples/settle/abutment.toml", out="out/abutment")

    from dask.distributed import Client
    railtrack.settle("abutment.toml", client=Client("tcp://HOST:8786"), out="out/abutment")

or from a shell, against a running scheduler:

    python -m railtrack.settle abutment.toml --scheduler tcp://HOST:8786 --out out/abutment

This process reads the settle file and its scenario once and runs the loop; every cycle sends
the settled zone to the workers, each runs one train on it (`railtrack settle`'s run, bit for
bit), and the results come back to the loop, which applies the law and writes the files.
"""

from __future__ import annotations

import os
import sys
import time
import types
from pathlib import Path
from typing import Optional, Sequence, Union

from .. import _native

__all__ = ["settle", "SettleResult"]


class SettleResult(dict):
    """What a settlement did: `out`, `name`, `ran` (cycles), `day`, `max_settlement_m` and
    `wall_time_s`; `settlement_csv` and `summary_json` are the paths of the outputs."""

    def __getattr__(self, k):
        try:
            return self[k]
        except KeyError as e:
            raise AttributeError(k) from e


def _job(source_json: str, train: int, settlement_m):
    """One train's run on a worker (module level, so Dask can ship it)."""
    return _native.settle_job(source_json, int(train), list(settlement_m))


def settle(settle_file: Union[str, os.PathLike], client=None, out: Optional[Union[str, os.PathLike]] = None,
           resume: bool = False, overrides: Optional[Sequence[str]] = None, workers: Optional[int] = None,
           plots: bool = True) -> SettleResult:
    """Runs a settle file and writes `settlement.csv`, `state.json`, `settle_summary.json` and
    the plots into `out` (default `out/<file name>`), as `railtrack settle` does.

    - `client`: a `dask.distributed.Client`; without it the trains run on `workers` local
      threads (default: every core).
    - `resume`: continue from `state.json` in `out`; without it a directory that holds a
      settlement is refused.
    - `overrides`: `KEY=VALUE` overrides of the settle file's keys (as `--set`).

    Raises `ValueError` for a bad settle file (the message names the key and what is allowed)
    and `RuntimeError` for a failed run or an output directory that cannot be used.
    """
    source_json, name, n_trains = _native.settle_source(str(settle_file), list(overrides or []))
    out = Path(out) if out is not None else Path("out") / Path(settle_file).stem
    started = time.perf_counter()
    runner = None
    if client is not None:
        [src] = client.scatter([source_json], broadcast=True)

        def runner(settlement_m):
            futures = [client.submit(_job, src, t, settlement_m, pure=False) for t in range(n_trains)]
            return client.gather(futures)

    n = workers if workers is not None else (os.cpu_count() or 1)
    ran, _wall, day, smax = _native.settle_run(source_json, str(out), int(n), bool(resume), bool(plots), runner)
    return SettleResult(
        out=str(out),
        name=name,
        ran=ran,
        day=day,
        max_settlement_m=smax,
        wall_time_s=time.perf_counter() - started,
        settlement_csv=str(out / "settlement.csv"),
        summary_json=str(out / "settle_summary.json"),
    )


class _CallableModule(types.ModuleType):
    """`railtrack.settle` is this module and the function at once: `railtrack.settle(file)`."""

    def __call__(self, *args, **kwargs):
        return settle(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
