"""``contextnet3d train``, ``evaluate``, ``cv`` and ``ablation``: training runs and
their scores, over ``contextnet3d.train``.

``torchrun --nproc-per-node K -m contextnet3d train ...`` runs the same command in K
processes (DistributedDataParallel)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from contextnet3d import DataFormatError

EXIT_DATA, EXIT_USAGE, EXIT_IO, EXIT_INTERRUPTED = 1, 2, 3, 130


def _progress(args: argparse.Namespace) -> bool:
    # Bars only on a terminal: in CI logs and files they are noise.
    return not args.quiet and sys.stderr.isatty()


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="a shipped config (paper_cls, tiny_semseg, ...) or a YAML file")
    p.add_argument("--data", required=True, type=Path, help="the prepared dataset folder")
    p.add_argument("--out", required=True, type=Path, help="the run (or experiment) folder")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set optim.lr=0.002 (repeatable)")  # fmt: skip
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars")


def register(commands: Any) -> None:
    from contextnet3d.train.config import shipped_configs

    shipped = ", ".join(shipped_configs())
    p = commands.add_parser(
        "train", help="train a network (ModelNet40, ShapeNet part or S3DIS, by the config's task)",
        description=f"Train one run. Shipped configs: {shipped}. The run folder gets config.yaml, "
        "metrics.jsonl, tensorboard/, checkpoints/last.pt and best.pt, results.json.",
    )  # fmt: skip
    _common(p)
    p.add_argument("--resume", action="store_true", help="continue the run in --out from checkpoints/last.pt")
    p.set_defaults(run=run_train)

    p = commands.add_parser(
        "evaluate", help="score a trained run or checkpoint on its test split",
        description="Print the scores as a table in the paper's layout and write <checkpoint>.<split>.json/.csv "
        "beside the checkpoint. S3DIS: the held-out area's blocks (PointNet's protocol).",
    )  # fmt: skip
    p.add_argument("checkpoint", type=Path, help="a run folder (its best.pt) or a .pt file")
    p.add_argument("--data", required=True, type=Path, help="the prepared dataset folder")
    p.add_argument("--batch-size", type=int, default=None, help="default: the run's per-process batch")
    p.add_argument("--device", default="auto", help="auto, cpu, cuda, cuda:K")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars")
    p.add_argument("--whole-rooms", action="store_true",
                   help="S3DIS: also label every original point of the test area's rooms (DATA/rooms, "
                   "prepare s3dis --collect) and score those, beside the block protocol")  # fmt: skip
    p.add_argument("--stride", type=float, default=0.5, help="--whole-rooms: metres between block origins")
    p.set_defaults(run=run_evaluate)

    p = commands.add_parser(
        "cv", help="S3DIS 6-fold cross-validation, pooled as the paper reports it",
        description="Train on five areas and test on the sixth, for each fold (OUT/fold_K); resumes fold by fold.",
    )
    _common(p)
    p.add_argument("--folds", default="1,2,3,4,5,6", help="folds to run (default all six)")
    p.set_defaults(run=run_cv)

    p = commands.add_parser(
        "ablation", help="train the rows of the paper's ablation table",
        description="Each row (k-d baseline, only local / global / progressive, each pair, all three) with the "
        "same config, budget and seed, in OUT/<row>; resumes row by row.",
    )
    _common(p)
    p.add_argument("--variants", action="store_true",
                   help="also the choices the paper leaves open (gate identity / linear, no g(Y) passing)")  # fmt: skip
    p.set_defaults(run=run_ablation)


RESUME_HINT = "interrupted; rerun the same command with --resume to continue from the last checkpoint"


def run_guarded(work: Any, *, interrupted: str = RESUME_HINT) -> int:
    """Runs ``work()`` and turns the failures a user can act on into a message and
    an exit code (every command that trains: train, evaluate, cv, ablation, demo);
    ``interrupted`` is what a Ctrl-C is told."""
    from contextnet3d.train.config import ConfigError
    from contextnet3d.train.loop import RunFolderError, TrainingDiverged

    try:
        return int(work())
    except KeyboardInterrupt:
        print(interrupted, file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ConfigError, RunFolderError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except (DataFormatError, TrainingDiverged) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_DATA
    except OSError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_IO


def run_train(args: argparse.Namespace) -> int:
    from contextnet3d.train.config import load_config
    from contextnet3d.train.loop import Trainer

    def work() -> int:
        if args.resume and (args.out / "config.yaml").is_file() and not args.overrides:
            # The run's own resolved config: the shipped one may have changed since.
            config = load_config(args.out / "config.yaml")
        else:
            config = load_config(args.config, args.overrides)
        trainer = Trainer(config, args.data, args.out, resume=args.resume, progress=_progress(args),
                          report=None if args.quiet else print)  # fmt: skip
        summary = trainer.fit()
        if trainer.world.is_main:
            main = trainer.task.main_metric
            print(f"{args.out}: {main} {summary[main]:.4f} after {trainer.position.step} steps")
        return 0

    return run_guarded(work)


def run_evaluate(args: argparse.Namespace) -> int:
    from contextnet3d.metrics import format_table, write_results
    from contextnet3d.train.checkpoints import load_checkpoint
    from contextnet3d.train.config import config_from_dict
    from contextnet3d.train.evaluation import results_stem, score
    from contextnet3d.train.precision import resolve_device, resolve_precision
    from contextnet3d.train.tasks import make_task

    def work() -> int:
        device = resolve_device(args.device)
        state = load_checkpoint(args.checkpoint, map_location=device)
        config = config_from_dict(state["config"])
        task = make_task(config, args.data)
        model = task.build_model().to(device)
        model.load_state_dict(state["model"])
        batch = args.batch_size or max(1, config.optim.batch_size // state["world_size"])
        summary, metric = score(
            task, model, task.dataset("val"), device=device,
            precision=resolve_precision(config.run.precision, device), batch_size=batch,
            workers=config.data.workers, seed=config.run.seed, progress=_progress(args),
        )  # fmt: skip
        path = Path(state["path"])
        results = {"checkpoint": str(path), "step": state["step"], "task": config.task, **summary}
        values = task.table_values(metric)
        table = format_table(config.model.name, values, list(values))
        if args.whole_rooms:
            from contextnet3d.train.evaluation import score_whole_rooms

            rooms_dir = Path(config.data.rooms)
            rooms_dir = rooms_dir if rooms_dir.is_absolute() else args.data / rooms_dir
            whole, whole_metric = score_whole_rooms(
                task, model, rooms_dir, config.data.test_area, device=device, batch_size=batch,
                seed=config.run.seed, stride=args.stride, progress=_progress(args),
            )  # fmt: skip
            results = {**results, "whole_rooms": whole}
            whole_values = task.table_values(whole_metric)
            table = (
                f"PointNet's protocol (sampled points of the blocks):\n{table}\n"
                f"Every original point of {whole['rooms']} rooms ({whole['points']} points):\n"
                + format_table(config.model.name, whole_values, list(whole_values))
            )
        write_results(results_stem(path, "test"), results)
        print(table)
        return 0

    return run_guarded(work)


def run_cv(args: argparse.Namespace) -> int:
    from contextnet3d.metrics import format_table, write_results
    from contextnet3d.train.experiments import cross_validate

    def work() -> int:
        folds = [int(k) for k in args.folds.split(",")]
        result = cross_validate(args.config, args.data, args.out, overrides=args.overrides, folds=folds,
                                progress=_progress(args))  # fmt: skip
        write_results(args.out / "cv", result["pooled"])
        pooled = result["pooled"]
        values = {"mIoU": pooled["miou"], "OA": pooled["overall_accuracy"],
                  "mAcc": pooled["mean_class_accuracy"], **pooled["iou"]}  # fmt: skip
        print(format_table(f"{len(folds)}-fold", values, list(values)))
        return 0

    return run_guarded(work)


def run_ablation(args: argparse.Namespace) -> int:
    from contextnet3d.io import write_atomically
    from contextnet3d.train.experiments import ablation

    def work() -> int:
        table = ablation(args.config, args.data, args.out, overrides=args.overrides, variants=args.variants,
                         progress=_progress(args))  # fmt: skip
        write_atomically(args.out / "ablation.json", lambda p: p.write_text(json.dumps(table, indent=2)))
        width = max(map(len, table))
        first = next(iter(table.values()))
        keys = [k for k in ("miou", "overall_accuracy", "instance_miou", "class_miou") if k in first]
        lines = [f"{'':{width}}  " + "  ".join(f"{k:>16}" for k in keys)]
        lines += [f"{name:{width}}  " + "  ".join(f"{100 * row[k]:16.1f}" for k in keys) for name, row in table.items()]
        print("\n".join(lines))
        return 0

    return run_guarded(work)
