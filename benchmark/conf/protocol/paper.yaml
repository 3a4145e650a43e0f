# The paper's fine-tuning (Sec. 4.4 and supplement): start from TimeSformer pretrained on
# Kinetics-600 (Time2Col: ImageNet VGG-13-bn; depth input sums the first layer over RGB), then
# SGD, lr 1e-4, x0.1 at epochs 25, 35, 45; 224 px, 8 blocks, 8 heads, width 768. For GPUs
# (trainer.accelerator=gpu). `pretrained: true` makes every trainable adapter start from
# pretrained weights: model.init=PATH, else its standard file in paths.pretrained (a missing file
# is an error that names it, where to get it and where to put it; docs/adapters.md, "Pretrained
# weights"). Without the weights use protocol=paper_scratch.
name: paper
size: paper
pretrained: true
image_size: 224
batch_size: 8
eval_batch_size: 16
max_epochs: 50
limit_train_batches: 1.0
limit_val_batches: 1.0
heatmap_sigma: 6.0
num_workers: 4
optimizer: {name: sgd, lr: 1.0e-4, weight_decay: 0.0, momentum: 0.9}
scheduler: {name: multistep, milestones: [25, 35, 45], gamma: 0.1, warmup_fraction: 0.0}
loss_weights: {col: 1.0, joint: 1.0, map: 1.0}
monitor: {metric: val/loss, mode: min}
