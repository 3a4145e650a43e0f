# The default protocol: sized so that every training behind Tables 1 and 2 on synth_small
# (8 trainings, each evaluated on both splits) fits in 120 minutes on a 2-core CPU.
# Each epoch draws 100 random batches of the training subset (800 windows), so a training
# sees 9,600 windows (about 2.2 passes over synth_small's 4,392 training windows); after every
# epoch the whole val subset is scored (loss terms, col AUROC, Col, F1@4) for selection and curves.
# 12 epochs, not 6: every leaderboard training gained val col AUROC (+0.011 to +0.035; the paper's
# model 0.824 -> 0.835, Time2Col 0.927 -> 0.946) and was still improving (docs/protocol.md, "The budget").
# Inputs are standardised inside the adapters (baselines.common.INPUT_STATS).
# fp32 eager (bf16 autocast is far slower on CPUs without AMX).
name: cpu
size: cpu
# Every transformer starts from a shipped simulator-pretrained backbone (SHIPPED_INIT: a size=cpu
# TimeSformer taught to regress patch depth from RGB on the training subset, baselines/backbone.py),
# as the paper's start from Kinetics-600: with joint space-time attention for 3D ST and 4D full
# (val col BCE lower on all six of their rows), divided for 4D divided; Time2Col and adapters that
# ship no weights start from random weights; pretrained=false trains every adapter from scratch.
pretrained: shipped
image_size: 64
batch_size: 8
eval_batch_size: 32
max_epochs: 12
limit_train_batches: 100
limit_val_batches: 1.0
heatmap_sigma: 2.0
num_workers: 0
# The tensors the init file gave (the backbone) train at 0.3 x lr, the heads and view embedding at lr:
# val col AUROC +0.020 to +0.036 on root 3D ST, 4D divided and the paper's model (docs/protocol.md,
# "A gentler fine-tune"); Time2Col loads no file, so it trains as before.
optimizer: {name: adamw, lr: 1.0e-3, weight_decay: 0.05, momentum: 0.0, init_lr_scale: 0.3}
scheduler: {name: cosine, milestones: [], gamma: 1.0, warmup_fraction: 0.05}
# The col term weighs 5x: the map KL (3.4) and the joint sum (10 BCEs, 3.5) otherwise dominate the
# backbone's gradient. A colliding joint's BCE weighs 2x a free one's (joint_pos), so the joint head
# names a joint it believes at 1/3 or more (F1@N thresholds each joint at 0.5, and no joint collides
# in more than a third of the positive windows); the joint term is halved to keep its share of the
# gradient. Model selection: the col BCE over the whole val subset (626 windows).
# Measured one change at a time on val: docs/protocol.md, research/recipe.py.
loss_weights: {col: 5.0, joint: 0.5, map: 1.0, joint_pos: 2.0}
monitor: {metric: val/col, mode: min}
