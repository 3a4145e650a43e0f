# copilot-synth tier "full" (docs/simulator.md). Keys under generator: are exactly
# benchmark.sim.config.SynthConfig's fields; sequences_per_scene counts attempted rollouts.
name: synth_full
kind: synth
generator:
  name: synth_full
  seed: 13
  num_scenes: 100
  sequences_per_scene: 60
  image_size: 64
  fov_deg: 90.0
  rooms: [1, 4]
  furniture: [15, 40]
  speed: [0.6, 1.6]
  height: [1.5, 1.95]
  girth: [0.85, 1.2]
  aim_fraction: 0.85
  aim_seconds: [1.5, 10.0]
  turn_rate_deg: 30.0
  contact_samples: 12
  contact_sample_radius: 0.08
  visibility_tolerance: 0.08
