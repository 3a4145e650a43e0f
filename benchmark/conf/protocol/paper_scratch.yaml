# The paper's model size from random weights, for GPU users without the pretrained files.
# SGD at 1e-4 (protocol=paper) only fine-tunes; from scratch this uses what the CPU recipe
# measured (protocol=cpu, research/recipe.py): AdamW with weight decay, a linear warm-up then
# cosine decay, the col term weighted 5x, colliding joints 2x (joint term halved), selection by
# the val col BCE, and more epochs. The lr is the CPU recipe's 1e-3 scaled by its width over this
# one's (96 / 768, Adam's usual 1/width rule), rounded. UNTESTED ON A GPU: no GPU was available
# when this was written (leaderboards/runtime.md); scripts/gpu_check.sh runs a few hundred steps.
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
loss_weights: {col: 5.0, joint: 0.5, map: 1.0, joint_pos: 2.0}
monitor: {metric: val/col, mode: min}
