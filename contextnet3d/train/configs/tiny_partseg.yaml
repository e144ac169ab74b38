# The paper_partseg pipeline sized for a few minutes on a 2-core CPU: the narrow
# tiny_partseg network, 512 points, 20 epochs.
task: partseg
data:
  num_points: 512
  normals: false
  val_split: test
  workers: 0
model:
  name: tiny_partseg
optim:
  batch_size: 16
  epochs: 20
  lr: 0.003
  lr_decay: 0.5
  lr_decay_samples: 4000
  bn_decay_samples: 8000
augment:
  scale_low: 0.8
  scale_high: 1.25
  jitter_sigma: 0.01
  jitter_clip: 0.05
run:
  log_every: 10
