# The paper's model size from random weights, for GPU users without the pretrained files.
# SGD at 1e-4 (protocol=paper) only fine-tunes; a width-768 transformer trained from scratch
# needs what the CPU recipe uses (protocol=cpu, issue 9): AdamW with decoupled weight decay
# (none on biases, norms and embeddings), a linear warm-up then cosine decay, selection by val
# Col, and more epochs. The lr is lower than the CPU recipe's 5e-4 because the model is 8x
# wider at the same batch size. UNTESTED ON A GPU: no GPU was available when this was written
# (leaderboards/runtime.md); scripts/gpu_check.sh runs a few hundred steps of it.
name: paper_scratch
size: paper
image_size: 224
batch_size: 8
eval_batch_size: 16
max_epochs: 100
limit_train_batches: 1.0
limit_val_batches: 1.0
heatmap_sigma: 6.0
num_workers: 4
optimizer: {name: adamw, lr: 1.0e-4, weight_decay: 0.05, momentum: 0.0}
scheduler: {name: cosine, milestones: [], gamma: 1.0, warmup_fraction: 0.05}
loss_weights: {col: 1.0, joint: 1.0, map: 1.0}
monitor: {metric: val/col, mode: min}
