# copilot-synth tier "small" (docs/simulator.md): the shared settings of data/base/synth.yaml
# with this tier's name, seed and size.
defaults:
  - base/synth@_here_
  - _self_
name: synth_small
# What generating it took, measured (`run` says so before it generates).
expected: "4.8 GB, 12 min 54 s at 2 workers on a 2-core AMD EPYC (5 min 45 s on a 2-core Intel Xeon)"
generator:
  name: synth_small
  seed: 11
  num_scenes: 40
  sequences_per_scene: 60
