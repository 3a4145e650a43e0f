# Seconds on a laptop: proves the pipeline end to end (tests); numbers are meaningless.
name: smoke
size: tiny
image_size: 64
batch_size: 4
eval_batch_size: 8
max_epochs: 1
limit_train_batches: 2
limit_val_batches: 1
heatmap_sigma: 2.0
num_workers: 0
optimizer: {name: adamw, lr: 1.0e-3, weight_decay: 0.0, momentum: 0.0}
scheduler: {name: constant, milestones: [], gamma: 1.0, warmup_fraction: 0.0}
loss_weights: {col: 1.0, joint: 1.0, map: 1.0}
monitor: {metric: val/loss, mode: min}
