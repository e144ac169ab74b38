# The paper_semseg pipeline sized for a few minutes on a 2-core CPU: the narrow
# tiny_semseg network, blocks resampled to 1024 points, 10 epochs.
task: semseg
data:
  num_points: 1024
  test_area: 6
  channels: pointnet9
  blocks: grid
  workers: 0
model:
  name: tiny_semseg
optim:
  batch_size: 8
  epochs: 10
  lr: 0.003
  lr_decay: 0.5
  lr_decay_samples: 4000
  bn_decay_samples: 4000
run:
  log_every: 10
