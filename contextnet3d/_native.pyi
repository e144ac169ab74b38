"""Type stub for the Rust extension module (rust/py). Checked by mypy.stubtest
in tests/test_native_stub.py so it cannot drift from the module."""

import os
from typing import Any, Literal, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "DataFormatError",
    "LockedOutput",
    "check_block_arguments",
    "check_block_options",
    "check_disk",
    "check_memory",
    "check_paths",
    "check_threads",
    "RandomBlockSampler",
    "accumulate_passes",
    "cover_blocks",
    "farthest_point_sample",
    "find_rooms",
    "kd_order",
    "load_room",
    "num_threads",
    "pass_inputs",
    "prepare_run",
    "random_blocks",
    "read_prepared_header",
    "read_room_file",
    "resample",
    "room_blocks",
    "sample_surface",
    "set_num_threads",
    "verify_prepared",
    "SceneReader",
    "read_scene",
    "write_las_with_labels",
    "write_ply",
]

class DataFormatError(ValueError):
    """A data file holds content that cannot be read; the message names the file and line."""

def kd_order(points: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Balanced k-d tree order: (N, 3) -> (N,), (B, N, 3) -> (B, N); N a power of two.
    Ties on a node's split axis fall to the other two coordinates (in axis order), then
    the original index, so a shuffled cloud gets the same point sequence."""

def cover_blocks(
    xy: npt.ArrayLike,
    maxima: tuple[float, float],
    *,
    block_size: float,
    stride: float,
    num_point: int,
    seed: int,
    core: npt.ArrayLike | None = None,
) -> dict[str, Any]:
    """The blocks of the stride grid holding the points xy ((N, 2) float64, shifted)
    and each block's passes of num_point points without replacement: grid (B, 2),
    counts (B,), pass_block (P,), pass_points (P, num_point) int64, pass_weights
    (P, num_point) float32. core: (N,) uint8, only the blocks holding one of its points."""

def pass_inputs(
    xyz: npt.ArrayLike,
    rgb: npt.ArrayLike | None,
    pass_points: npt.ArrayLike,
    pass_weights: npt.ArrayLike,
    origins: npt.ArrayLike,
    maxima: tuple[float, float, float],
    *,
    block_size: float,
    features: str,
    channels: int,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int64], npt.NDArray[np.float32]]:
    """The network input of passes: their 9 channels (the training blocks' rules), the
    first `channels` kept, in k-d order per pass; with each slot's scene index and
    weight in the same order."""

def accumulate_passes(
    sums: npt.NDArray[np.float64],
    counts: npt.NDArray[np.float64],
    index: npt.ArrayLike,
    probabilities: npt.ArrayLike,
    weight: npt.ArrayLike,
) -> None:
    """sums[index[s]] += probabilities[s] * weight[s] and counts[index[s]] += weight[s],
    in float64, slot after slot, in place."""

def resample(
    n: int,
    num_point: int,
    *,
    seed: int,
    mode: Literal["no-replacement", "pointnet"] = "no-replacement",
) -> npt.NDArray[np.int64]:
    """num_point indices into n points, deterministic for seed. A num_point too large
    for this machine's memory is a MemoryError, raised before allocating."""

def sample_surface(
    vertices: npt.ArrayLike, faces: npt.ArrayLike, n: int, *, seed: int
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.int64]]:
    """(points (n, 3), normals (n, 3), face_index (n,)) sampled uniformly by area."""

def farthest_point_sample(
    points: npt.ArrayLike, n: int, *, start: int = 0
) -> npt.NDArray[np.int64]:
    """Greedy farthest point sampling: (N, 3) -> (n,), (B, N, 3) -> (B, n). For n <= N
    the indices are distinct; at equal distances the lowest unpicked index wins."""

def set_num_threads(num_threads: int) -> None:
    """Sets the worker-thread count of every parallel kernel: 1 to 4 per logical core
    (at least 64 allowed); more is a ValueError, as in CONTEXTNET3D_NUM_THREADS."""

def num_threads() -> int:
    """The worker-thread count of the parallel kernels."""

# --- S3DIS preparation (rust/py/src/{s3dis,options,prepare}.rs); typed wrappers in contextnet3d.s3dis ---
# `options` is a contextnet3d.blocks.BlockOptions (any object with its fields).

def load_room(
    room_dir: str, *, on_bad_line: Literal["error", "skip"] = "error"
) -> dict[str, Any]:
    """Fields of a raw S3DIS room: area, name, xyz, offset, rgb, label, report, xy64, sources."""

def room_blocks(
    xyz: npt.ArrayLike,
    rgb: npt.ArrayLike,
    label: npt.ArrayLike,
    options: Any,
    *,
    xy64: npt.ArrayLike | None = None,
    sources: list[tuple[str, int]] = ...,
) -> tuple[
    npt.NDArray[np.float32],
    npt.NDArray[np.uint8],
    npt.NDArray[np.int64],
    npt.NDArray[np.float64],
    npt.NDArray[np.int64],
]:
    """(features (B, N, 9), labels (B, N), indices (B, N), origins (B, 2), counts (B,))."""

def random_blocks(
    xyz: npt.ArrayLike,
    rgb: npt.ArrayLike,
    label: npt.ArrayLike,
    options: Any,
    *,
    count: int,
    attempts: int,
) -> tuple[
    npt.NDArray[np.float32],
    npt.NDArray[np.uint8],
    npt.NDArray[np.int64],
    npt.NDArray[np.float64],
    npt.NDArray[np.int64],
]:
    """Blocks centred on random room points: the same five arrays as room_blocks."""

@final
class RandomBlockSampler:
    """A room indexed once for random_blocks draws (holds copies of the arrays)."""

    def __new__(
        cls,
        xyz: npt.ArrayLike,
        rgb: npt.ArrayLike,
        label: npt.ArrayLike,
        options: Any,
        *,
        attempts: int,
    ) -> RandomBlockSampler: ...
    def draw(
        self, count: int, seed: int
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.uint8],
        npt.NDArray[np.int64],
        npt.NDArray[np.float64],
        npt.NDArray[np.int64],
    ]:
        """count blocks drawn from seed: the same five arrays as random_blocks."""
    def __len__(self) -> int: ...

def find_rooms(input: str, *, areas: list[int] = ...) -> list[tuple[str, str, str, bool]]:
    """(area, name, path, cached) of every room under a raw tree, an Area folder or a collect output."""

@final
class LockedOutput:
    """The lock on an output folder, held until release() or the end of a with block."""

    def __new__(cls, out: str, *, wait: bool = False) -> LockedOutput: ...
    @property
    def path(self) -> str: ...
    def release(self) -> None: ...
    def __enter__(self) -> LockedOutput: ...
    def __exit__(self, *_exc: object) -> bool: ...

def read_prepared_header(path: str, kind: str) -> dict[str, Any]:
    """Checked header of a .room/.blocks file: arrays (name, dtype, shape, offset) and meta lines."""

def verify_prepared(path: str, kind: str) -> None:
    """Reads every array of a prepared file once and checks it against its checksum."""

def check_block_arguments(
    *,
    block_size: float,
    stride: float,
    num_point: int,
    min_points: int,
    seed: int,
    sampling: str,
    features: str,
    flags: bool = False,
) -> None:
    """Checks a run's block parameters as contextnet3d-blocks split does."""

def check_threads(threads: int, *, flags: bool = False) -> int:
    """Checks a thread count (>= 1)."""

def check_paths(raw: str, out: str) -> None:
    """Checks RAW (a folder of rooms) and OUT (not a file) before a run."""

def check_disk(rooms: list[tuple[str, str, str, bool]], out: str, *, options: Any = None) -> None:
    """Refuses a run whose estimated output exceeds OUT's free disk (options: a split's BlockOptions, None for collect)."""

def check_memory(
    rooms: list[tuple[str, str, str, bool]],
    *,
    options: Any = None,
    rooms_in_flight: int = 1,
    flags: bool = False,
) -> None:
    """Refuses a run whose largest rooms in flight need more memory than is available."""

def check_block_options(options: Any) -> None:
    """Checks a contextnet3d.blocks.BlockOptions as the kernels take it (ValueError naming the field)."""

def prepare_run(
    inputs: list[str],
    out: str,
    options: Any = None,
    *,
    areas: list[int] = ...,
    on_bad_line: str = "error",
    wait_for_lock: bool = False,
    progress: Any = None,
    flags: bool = False,
) -> dict[str, Any]:
    """The core's preparation loop: collect (options None) or split every room of inputs into out;
    {"rooms": [...], "failures": [(room, exception)], "not_written": [exception], "summary": str}."""

def read_room_file(path: str) -> dict[str, Any]:
    """Fields of a cached .room file (as load_room)."""

# --- Scenes (rust/py/src/scenes.rs); typed wrappers in contextnet3d.scenes ---

def read_scene(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Fields of a scene: name, offset, xyz, xy64, rgb (or None), labels (or None), source, format."""

def write_ply(
    path: str | os.PathLike[str],
    xyz: npt.ArrayLike,
    rgb: npt.ArrayLike | None = None,
    labels: npt.ArrayLike | None = None,
) -> None:
    """Binary little-endian PLY: double x y z, uchar red green blue, uchar label; atomic."""

def write_las_with_labels(
    input: str | os.PathLike[str],
    output: str | os.PathLike[str],
    labels: npt.ArrayLike,
    *,
    chunk_points: int = ...,
) -> None:
    """Copies a LAS/LAZ file with only its classification set to labels; streaming, atomic."""

@final
class SceneReader:
    """A scan's points a chunk at a time, in file order, float64."""

    def __new__(cls, path: str | os.PathLike[str]) -> SceneReader: ...
    def __len__(self) -> int: ...
    @property
    def format(self) -> str: ...
    @property
    def path(self) -> str: ...
    def bounds(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]: ...
    def read_chunk(self, max_points: int) -> dict[str, Any] | None: ...
    def close(self) -> None: ...
