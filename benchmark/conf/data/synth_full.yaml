# copilot-synth tier "full" (docs/simulator.md): the shared settings of data/base/synth.yaml
# with this tier's name, seed and size.
defaults:
  - base/synth@_here_
  - _self_
name: synth_full
generator:
  name: synth_full
  seed: 13
  num_scenes: 100
  sequences_per_scene: 60
