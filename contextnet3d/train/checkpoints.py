"""Checkpoints: everything a run needs to continue exactly where it stopped.

A checkpoint holds the model (unwrapped from DistributedDataParallel), optimiser,
scheduler and gradient-scaler states, the random states of Python, numpy and torch
(CPU and CUDA), the loop position (epoch, step, steps done in the epoch), the
resolved config and what the network expects as input (``model_record``). Data
order and augmentation are pure functions of (seed, epoch, index), so the position
is all the data side needs. Files are written to a temporary and renamed.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from contextnet3d.io import write_atomically

FORMAT_VERSION = 1


def rng_states() -> dict[str, Any]:
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }


def restore_rng_states(states: dict[str, Any]) -> None:
    random.setstate(states["python"])
    np.random.set_state(states["numpy"])
    torch.set_rng_state(states["torch"])
    if states["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda p: torch.save({"format": FORMAT_VERSION, **state}, p))


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """A checkpoint file, or ``RUN/checkpoints/best.pt`` (else ``last.pt``) of a run folder."""
    path = Path(path)
    if path.is_dir():
        for name in ("best.pt", "last.pt"):
            candidate = path / "checkpoints" / name
            if candidate.is_file():
                path = candidate
                break
        else:
            raise FileNotFoundError(f"{path}: no checkpoints/best.pt or checkpoints/last.pt (is this a run folder?)")
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} not found")
    # weights_only=False: the checkpoint holds RNG states and plain dicts written by
    # this package; only load checkpoints you made or trust.
    state = torch.load(path, map_location=map_location, weights_only=False)
    if not isinstance(state, dict) or state.get("format") != FORMAT_VERSION:
        raise ValueError(f"{path} is not a contextnet3d checkpoint (format {FORMAT_VERSION})")
    state["path"] = str(path)
    return state
