"""`python -m railtrack.sweep STUDY.toml --scheduler tcp://HOST:PORT [--out DIR] [--resume]`."""

from __future__ import annotations

import argparse
import sys

from . import sweep


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m railtrack.sweep",
        description="Run a railtrack study (as `railtrack sweep`) on a Dask cluster, or on local "
                    "threads without --scheduler.")
    p.add_argument("study", help="study file (TOML)")
    p.add_argument("--scheduler", help="address of a dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--out", help="output directory (default out/<study name>)")
    p.add_argument("--resume", action="store_true", help="run only the cases the directory lacks")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key for every case (repeatable)")
    p.add_argument("--workers", type=int, help="local threads without --scheduler (default: all cores)")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    a = p.parse_args(argv)
    client = None
    if a.scheduler:
        from dask.distributed import Client
        client = Client(a.scheduler)
    try:
        r = sweep(a.study, client=client, out=a.out, resume=a.resume, overrides=a.sets,
                  workers=a.workers, plots=not a.no_plots, progress=True)
    except (ValueError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        if client is not None:
            client.close()
    rate = r.ran / max(r.wall_time_s, 1e-9)
    print(f"{r.ran} case(s) run in {r.wall_time_s:.2f} s ({rate:.2f} cases/s), "
          f"{r.resumed} resumed; {r.finished} of {r.n_cases} finished in {r.out}")
    for cid, msg in r.failures:
        print(f"case {cid} failed: {msg}", file=sys.stderr)
    return 0 if not r.failures else 2


if __name__ == "__main__":
    sys.exit(main())
