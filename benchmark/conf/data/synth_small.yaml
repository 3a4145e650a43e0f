# copilot-synth tier "small" (docs/simulator.md): the shared settings of data/base/synth.yaml
# with this tier's name, seed and size.
defaults:
  - base/synth@_here_
  - _self_
name: synth_small
generator:
  name: synth_small
  seed: 11
  num_scenes: 40
  sequences_per_scene: 60
