# ModelNet40 classification with the paper's network and PointNet's published
# recipe (train.py): 1024 points, batch 32, 250 epochs, Adam lr 0.001 x 0.7 every
# 200,000 samples (floor 1e-5), BatchNorm momentum 0.5 halving every 200,000
# samples down to 0.01; rotation about the up axis (y in PointNet's files) and
# jitter N(0, 0.01^2) clipped at 0.05.
task: cls
data:
  num_points: 1024
  normals: false
model:
  name: paper_cls
optim:
  batch_size: 32
  epochs: 250
  lr: 0.001
  lr_decay: 0.7
  lr_decay_samples: 200000
  bn_decay_samples: 200000
augment:
  rotate: y
  jitter_sigma: 0.01
  jitter_clip: 0.05
