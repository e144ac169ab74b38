"""Any scene to training blocks: PLY, LAS/LAZ, PCD, npy and text files (and
S3DIS trees) through the Rust core's one preparation loop, the same as
``contextnet3d-blocks split``'s, into the layout S3DIS preparation writes
(``OUT/<area>/<room>.blocks``, ``manifest.parquet``, ``report.tsv``), which
:class:`contextnet3d.s3dis.PreparedBlocks` reads."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from typing import Any

from contextnet3d import _native
from contextnet3d.blocks import BlockOptions, block_options
from contextnet3d.s3dis.prepare import Preparation, raise_failures, run_preparation


def prepare_scenes(
    inputs: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    options: BlockOptions | None = None,
    *,
    progress: bool = True,
    raise_on_failure: bool = True,
    wait_for_lock: bool = False,
    **changes: Any,
) -> Preparation:
    """Cuts every scene of ``inputs`` into blocks.

    A scene file becomes the room named by its file stem in the area named
    by its folder: ``scans/tile_7.laz`` is written to
    ``out/scans/tile_7.blocks`` and is ``area="scans", room="tile_7"`` in
    the manifest. Two inputs that would write the same file are refused.
    A scene without colour has black points; one without labels has the
    label 255 (no label) on every point. Resumable, locked and checked like
    :func:`contextnet3d.s3dis.prepare` (the same loop).

    Args:
        inputs: scene files, folders of them, globs (``"scans/*.laz"``) and
            S3DIS trees, one or a list.
        out: the output folder.
        options: the block parameters (:class:`contextnet3d.blocks.BlockOptions`).
        progress: show a progress bar.
        raise_on_failure: raise the scenes' failures together at the end.
        wait_for_lock: wait for another run into ``out`` instead of failing.
        **changes: fields of :class:`BlockOptions` to change (``stride=0.5``).
    """
    options = block_options(options, changes)
    _native.check_block_arguments(**dataclasses.asdict(options))
    listed = [inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs)
    result = run_preparation(listed, out, options, None, "error", progress, wait_for_lock)
    if raise_on_failure:
        raise_failures(result)
    return result
