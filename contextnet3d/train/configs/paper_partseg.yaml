# ShapeNet part segmentation with the paper's network and PointNet's recipe
# (part_seg/train.py): 2048 points, batch 32, 200 epochs, Adam lr 0.001 x 0.5 every
# 337,620 samples, BatchNorm momentum step every 675,240 samples. The category is
# fed one-hot; prediction is the argmax over the category's own parts. Trained on
# train, scored on test (data.train_split=trainval to train on both).
task: partseg
data:
  num_points: 2048
  normals: false
  val_split: test
  train_split: train
model:
  name: paper_partseg
optim:
  batch_size: 32
  epochs: 200
  lr: 0.001
  lr_decay: 0.5
  lr_decay_samples: 337620
  bn_decay_samples: 675240
augment:
  scale_low: 0.8
  scale_high: 1.25
  jitter_sigma: 0.01
  jitter_clip: 0.05
