"""`python -m railtrack.settle SETTLE.toml --scheduler tcp://HOST:PORT [--out DIR] [--resume]`."""

from __future__ import annotations

import argparse
import sys

from . import settle


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m railtrack.settle",
        description="Run a railtrack settlement (as `railtrack settle`) with each cycle's trains "
                    "on a Dask cluster, or on local threads without --scheduler.")
    p.add_argument("settle", help="settle file (TOML)")
    p.add_argument("--scheduler", help="address of a dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--out", help="output directory (default out/<settle file name>)")
    p.add_argument("--resume", action="store_true", help="continue from the directory's state.json")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of the settle file (repeatable; the value is TOML)")
    p.add_argument("--workers", type=int, help="local threads without --scheduler (default: all cores)")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    a = p.parse_args(argv)
    client = None
    if a.scheduler:
        from dask.distributed import Client
        client = Client(a.scheduler)
    try:
        r = settle(a.settle, client=client, out=a.out, resume=a.resume, overrides=a.sets,
                   workers=a.workers, plots=not a.no_plots)
    except (ValueError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        if client is not None:
            client.close()
    print(f"{r.ran} cycle(s) in {r.wall_time_s:.1f} s; after day {r.day:g} the largest "
          f"settlement is {1e3 * r.max_settlement_m:.2f} mm; wrote {r.settlement_csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
