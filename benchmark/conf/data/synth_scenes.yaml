# copilot-synth tier "scenes" (docs/simulator.md): the paper's scene variety (160 scenes, more than
# the paper's 100) at about synth_small's number of attempted walks, so about its training windows and
# generation time. Its split is scene-held-out (splits/synth_scenes.sim2.v2.json): val is whole scenes
# in neither train nor a test subset, and the unseen-scenes test subset holds 32 scenes.
defaults:
  - base/synth@_here_
  - _self_
name: synth_scenes
# The split version `python -m benchmark.data.splits make` writes (benchmark/data/splits.py): v2, val made of whole scenes.
split_version: 2
generator:
  name: synth_scenes
  seed: 19
  num_scenes: 160
  sequences_per_scene: 16
