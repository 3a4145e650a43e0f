"""copilot-synth: the embedded MuJoCo simulator (scenes, body, motion, cameras, collision).

Entry point: ``simulate_scene(config, scene_index)`` (``benchmark.sim.simulate``). Import
it from there: importing this package alone does not load MuJoCo.
"""
