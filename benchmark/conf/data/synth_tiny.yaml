# copilot-synth tier "tiny" (docs/simulator.md): the shared settings of data/base/synth.yaml
# with this tier's name, seed and size.
defaults:
  - base/synth@_here_
  - _self_
name: synth_tiny
# What generating it took, measured (`run` says so before it generates).
expected: "33 MB, 14 s on a busy 2-core AMD EPYC"
generator:
  name: synth_tiny
  seed: 7
  num_scenes: 8
  sequences_per_scene: 2
