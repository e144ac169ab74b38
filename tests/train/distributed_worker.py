"""Run by torchrun from test_distributed.py: trains, then each rank saves its weights."""

import sys
from pathlib import Path

import torch

from contextnet3d.train import Trainer, load_config

data, run, *sets = sys.argv[1:]
trainer = Trainer(load_config("tiny_semseg", sets), data, run, progress=False)
rank = trainer.world.rank
trainer.fit()
torch.save(trainer.model.state_dict(), Path(run) / f"rank_{rank}.pt")
