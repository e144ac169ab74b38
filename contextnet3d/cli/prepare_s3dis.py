"""``contextnet3d prepare s3dis RAW OUT``: the same preparation as
``contextnet3d-blocks split`` (the same Rust code), from Python, with a tqdm
progress bar; optionally PointNet's HDF5 layout as well."""

from __future__ import annotations

import argparse
import re
import sys
from typing import Any

from contextnet3d import DataFormatError, _native, num_threads, set_num_threads

EXIT_DATA, EXIT_USAGE, EXIT_IO = 1, 2, 3
#: Report entries printed at the end of a run (all are in OUT/report.tsv).
SHOWN = 5
#: A failure at a line of a raw file (the core's ", line N: " with N >= 1).
_BAD_LINE = re.compile(r", line [1-9][0-9]*: ")


def _areas(text: str) -> list[int]:
    try:
        return [int(a) for a in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a list of area numbers (use e.g. 1,2,5)") from None


def add_block_arguments(p: argparse.ArgumentParser) -> None:
    """The block flags (those of ``contextnet3d-blocks split``), shared by
    ``prepare s3dis`` and ``prepare scenes``."""
    p.add_argument("--block-size", type=float, default=1.0, help="block side in metres (default 1.0)")
    p.add_argument("--stride", type=float, default=1.0, help="grid step in metres (default 1.0; PointNet's release used 0.5)")
    p.add_argument("--num-point", type=int, default=4096, help="points per block (default 4096)")
    p.add_argument("--min-points", type=int, default=100, help="drop blocks with fewer points (default 100)")
    p.add_argument(
        "--sampling", choices=["no-replacement", "pointnet"], default="no-replacement",
        help="no-replacement (default): distinct points, all plus evenly spread copies when too few; "
        "pointnet: PointNet's, with replacement when a block has more than --num-point",
    )  # fmt: skip
    p.add_argument(
        "--features", choices=["pointnet", "centered"], default="pointnet",
        help="pointnet (default): PointNet's 9 channels, x, y centred on the sampled minimum + block/2; "
        "centered: the same, x, y centred on the block's centre",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of every block's sampling (default 0)")


def block_options_of(args: argparse.Namespace) -> Any:
    """The :class:`~contextnet3d.blocks.BlockOptions` the block flags give."""
    from contextnet3d.blocks import BlockOptions

    return BlockOptions(
        block_size=args.block_size, stride=args.stride, num_point=args.num_point,
        min_points=args.min_points, sampling=args.sampling, features=args.features, seed=args.seed,
    )  # fmt: skip


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """--threads, --wait-for-lock and --quiet: how any preparation run goes."""
    p.add_argument("--threads", type=int, help="worker threads (default: every core)")
    p.add_argument("--wait-for-lock", action="store_true",
                   help="when another run is writing to OUT, wait for it to end (default: exit at once, naming it)")  # fmt: skip
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def check_run_arguments(args: argparse.Namespace, *, blocks: bool) -> None:
    """The thread count and (for a split) the block flags, checked by the core in
    the words of contextnet3d-blocks, before anything is read or made."""
    if args.threads is not None:
        set_num_threads(_native.check_threads(args.threads, flags=True))
    else:  # CONTEXTNET3D_NUM_THREADS, checked now rather than by the first room
        num_threads()
    if blocks:
        _native.check_block_arguments(
            block_size=args.block_size, stride=args.stride, num_point=args.num_point,
            min_points=args.min_points, seed=args.seed, sampling=args.sampling,
            features=args.features, flags=True,
        )  # fmt: skip


def report_run(result: Any, kind: str, *, bad_line_flag: bool = True) -> int | None:
    """Prints a run's summary, its first report entries and its failed rooms
    (as ``contextnet3d-blocks`` does); the exit code when rooms failed.
    ``bad_line_flag``: the command has --on-bad-line, so suggest it."""
    print(f"{kind}: {result.summary()}")
    report = result.report
    for entry in report[:SHOWN]:
        at = f":{entry.line}" if entry.line > 0 else ""  # line 0: an entry about a whole file
        print(f"  {entry.file}{at}: {entry.action}: {entry.text} ({entry.detail})")
    if len(report) > SHOWN:
        print(f"  ... and {len(report) - SHOWN} more")
    if result.failures:
        print(f"{len(result.failures)} rooms failed:", file=sys.stderr)
        for room, error in result.failures:
            print(f"  {room}: {error}", file=sys.stderr)
        if all(isinstance(e, DataFormatError) for _, e in result.failures):
            if bad_line_flag and any(_BAD_LINE.search(str(e)) for _, e in result.failures):  # not for a damaged file
                print("rerun with --on-bad-line skip to drop lines that cannot be repaired "
                      "(finished rooms are kept)", file=sys.stderr)  # fmt: skip
            return EXIT_DATA
        return EXIT_IO if any(isinstance(e, OSError) for _, e in result.failures) else EXIT_USAGE
    return None


def register(datasets: Any) -> None:
    p = datasets.add_parser(
        "s3dis",
        help="S3DIS rooms to training blocks (+ manifest.parquet)",
        description="Cut every S3DIS room into blocks: OUT/Area_N/<room>.blocks, "
        "OUT/manifest.parquet (one row per block) and OUT/report.tsv (every repaired or skipped line). "
        "Reruns keep rooms already done.",
    )
    p.add_argument("raw", help="the raw dataset (folder of Area_N), one Area_N folder, or a collect output")
    p.add_argument("out", help="output folder")
    add_block_arguments(p)
    p.add_argument("--areas", type=_areas, default=None, help="only these areas, e.g. 1,2,5")
    p.add_argument("--on-bad-line", choices=["error", "skip"], default="error",
                   help="lines no repair makes valid: fail the room (default) or skip them")  # fmt: skip
    p.add_argument("--collect", action="store_true",
                   help="only parse rooms into OUT/Area_N/<room>.room (memory-mappable), no blocks")  # fmt: skip
    p.add_argument("--hdf5", metavar="DIR", help="also export PointNet's HDF5 layout to DIR (needs h5py)")
    add_run_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from contextnet3d.s3dis import collect, export_hdf5, prepare

    try:
        check_run_arguments(args, blocks=not args.collect)
        # RAW and OUT, the disk and the memory, checked as (and in the words
        # of) contextnet3d-blocks; prepare() and collect() check them again,
        # naming keywords.
        _native.check_paths(args.raw, args.out)
        sources = _native.find_rooms(args.raw, areas=list(args.areas or []))
        options = None if args.collect else block_options_of(args)
        _native.check_disk(sources, args.out, options=options)
        _native.check_memory(sources, options=options, flags=True)
        if args.collect:
            result = collect(args.raw, args.out, areas=args.areas, on_bad_line=args.on_bad_line,
                             progress=not args.quiet, raise_on_failure=False,
                             wait_for_lock=args.wait_for_lock)  # fmt: skip
        else:
            result = prepare(
                args.raw, args.out, options, areas=args.areas, on_bad_line=args.on_bad_line,
                progress=not args.quiet, raise_on_failure=False, wait_for_lock=args.wait_for_lock,
            )  # fmt: skip
        failed = report_run(result, "collect" if args.collect else "split")
        if failed is not None:
            return failed
        if args.hdf5 and not args.collect:
            paths = export_hdf5(args.out, args.hdf5)
            print(f"hdf5: {len(paths)} files in {args.hdf5}")
    except DataFormatError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_DATA
    except OSError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO
    except (ValueError, ImportError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    return 0
