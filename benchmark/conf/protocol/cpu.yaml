# The default: sized so that every training behind Tables 1 and 2 on synth_small fits in
# about 90 minutes on a 2-core CPU (see README, "Leaderboards"). fp32, eager.
name: cpu
size: cpu
image_size: 64
batch_size: 16
eval_batch_size: 32
max_epochs: 4
limit_train_batches: 1.0
limit_val_batches: 1.0
heatmap_sigma: 2.0
num_workers: 0
optimizer: {name: adamw, lr: 5.0e-4, weight_decay: 0.05, momentum: 0.0}
scheduler: {name: cosine, milestones: [], gamma: 1.0, warmup_fraction: 0.05}
