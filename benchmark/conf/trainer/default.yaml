# Lightning Trainer settings: more devices or nodes are a setting here, e.g.
# trainer.accelerator=gpu trainer.devices=4 trainer.strategy=ddp (also on CPU:
# trainer.devices=2 trainer.strategy=ddp). Lightning re-launches the same command per rank;
# only rank 0 writes the run folder.
accelerator: cpu
devices: 1
num_nodes: 1
strategy: auto
precision: 32-true
deterministic: false
log_every_n_steps: 10
# csv (per-epoch curves in <training>/logs, read by curves.png, the convergence summary and
# `copilot-bench curves`) | tensorboard (also TensorBoard files in <training>/logs_tensorboard;
# needs the `tensorboard` extra) | none (no curves).
logger: csv
