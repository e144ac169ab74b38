# The paper_cls pipeline sized for a few minutes on a 2-core CPU: the narrow
# tiny_cls network, 256 points, 20 epochs, schedules scaled down with them.
task: cls
data:
  num_points: 256
  normals: false
  workers: 0
model:
  name: tiny_cls
optim:
  batch_size: 16
  epochs: 20
  lr: 0.003
  lr_decay: 0.7
  lr_decay_samples: 4000
  bn_decay_samples: 4000
augment:
  rotate: y
  jitter_sigma: 0.01
  jitter_clip: 0.05
run:
  log_every: 10
