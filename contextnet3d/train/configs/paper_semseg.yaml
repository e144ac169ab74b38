# S3DIS semantic segmentation with the paper's network and PointNet's recipe
# (sem_seg/train.py): blocks of 4096 points with the 9 channels, batch 24, 50 epochs,
# Adam lr 0.001 x 0.5 every 300,000 samples, BatchNorm momentum step every 300,000
# samples, no augmentation, Area 6 held out (data.test_area=k for the other folds).
task: semseg
data:
  num_points: 4096
  test_area: 6
  channels: pointnet9
  blocks: grid
model:
  name: paper_semseg
optim:
  batch_size: 24
  epochs: 50
  lr: 0.001
  lr_decay: 0.5
  lr_decay_samples: 300000
  bn_decay_samples: 300000
