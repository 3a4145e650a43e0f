# copilot-bench: one Hydra tree for every subcommand (`copilot-bench <command> key=value ...`).
# Groups: data/ (dataset tiers), model/ (adapters), split/, protocol/, trainer/, experiment/.
defaults:
  - paths: default
  - data: synth_scenes
  - model: copilot_4d_stv_full
  - split: unseen_scenes
  - protocol: cpu
  - trainer: default
  - optional experiment: null
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

seed: 0
# Continue an interrupted training from its last checkpoint instead of refusing to touch it.
resume: false
# Generation settings (`copilot-bench generate`, and automatic generation by `run`).
workers: 2
shard: null          # "k/n": build only scenes with index % n == k (merge with `generate merge=true`)
merge: false
# Command arguments (used by the command that needs them; null elsewhere).
sample: null         # show: sample id
out: null            # export-official / show / figures / predict: output folder; tables: the board folder (null: paths.leaderboards); pretrain: the .pyth to write
source: null         # import-official: folder in the authors' layout
name: null           # import-official: dataset name to create
predictions: null    # score / validate / compare: a predictions file (a run folder: its predictions.parquet)
other: null          # compare: the second predictions file
bundle: null         # submit: a submission folder (submission.json + <split>.parquet, docs/metrics.md)
checkpoint: null     # avoid / predict / figures / evaluate: a run folder or checkpoint file
subset: null         # evaluate / score / compare / validate: train | val | test_unseen_motions | test_unseen_scenes | all (null: the split's test subset)
video: null          # predict: a video file or folder
what: adapters       # ls: adapters | datasets | splits | protocols | experiments
stride_frames: null  # predict: steps between predictions at 30 Hz (null: 6, i.e. 5 Hz)
samples: 4           # figures: windows to draw
split_version: null  # make-split: the split version to write (null: the tier YAML's split_version, else 1)
# avoid: closed-loop collision avoidance (docs/avoid.md)
avoid: {delta_deg: 5.0, threshold: 0.5, side: each_step, max_sequences: null, figures: 6, subset: test}
# The bootstrap behind every interval and paired test: what a replicate resamples is `sequence`,
# `scene` (scenes, then the sequences within each drawn scene) or `auto` (scenes on the unseen-scenes
# test subset of a v2 split, sequences elsewhere; docs/metrics.md).
bootstrap: {replicates: 1000, seed: 0, unit: auto}
# How a trained model turns joint probabilities into named joints (docs/metrics.md, "The joint
# decision"): `val` fits one threshold per joint on the val subset once per training
# (decision.json beside model.pt) and applies it to every evaluation; `fixed` keeps 0.5.
joint_decision: val
# pretrain: the recipe of the backbone `model=` starts from, pretrained on `data=`'s train subset
# (`corpus`: a dataset generated with another seed whose every window joins the pool; docs/protocol.md)
pretrain: {steps: 2400, batch: 16, lr: 1.0e-3, seed: 0, shuffle: 0.0, corpus: null}
size: null           # profile: adapter size (cpu | paper | tiny); null uses the model config's
profile: {batch_size: 8, steps: 5, device: auto}

hydra:
  output_subdir: null
  run: {dir: .}
  sweep: {dir: "${paths.runs}/multirun", subdir: "${hydra.job.num}"}
  job: {chdir: false}
