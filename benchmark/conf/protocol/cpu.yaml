# The default protocol: sized so that every training behind Tables 1 and 2 on synth_small
# (8 trainings, each evaluated on both splits) fits in about 90 minutes on a 2-core CPU.
# Each epoch draws 100 random batches of the training subset (800 windows), so a training
# sees 4,800 windows (about 1.1 passes over synth_small's 4,392 training windows); model
# selection uses the val loss on 256 val windows after every epoch.
# fp32 eager (bf16 autocast is far slower on CPUs without AMX).
name: cpu
size: cpu
image_size: 64
batch_size: 8
eval_batch_size: 32
max_epochs: 6
limit_train_batches: 100
limit_val_batches: 1.0
heatmap_sigma: 2.0
num_workers: 0
optimizer: {name: adamw, lr: 5.0e-4, weight_decay: 0.05, momentum: 0.0}
scheduler: {name: cosine, milestones: [], gamma: 1.0, warmup_fraction: 0.05}
loss_weights: {col: 1.0, joint: 1.0, map: 1.0}
monitor: {metric: val/col, mode: min}
