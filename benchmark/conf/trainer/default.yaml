# Lightning Trainer settings: more devices or nodes are a setting here, e.g.
# trainer.accelerator=gpu trainer.devices=4 trainer.strategy=ddp, or on CPU
# trainer.devices=2 trainer.strategy=ddp_spawn.
accelerator: cpu
devices: 1
num_nodes: 1
strategy: auto
precision: 32-true
deterministic: false
log_every_n_steps: 10
