# SLURM through submitit (`pip install -e '.[slurm]'`, the hydra-submitit-launcher plugin).
# Each job of a Hydra multirun becomes one task of one SLURM job array:
#   copilot-bench run -m model=time2col,copilot_3d_st split=unseen_scenes hydra/launcher=slurm
#   copilot-bench generate -m data=synth_full shard=0/4,1/4,2/4,3/4 hydra/launcher=slurm hydra.launcher.gpus_per_node=null
# Every field can be overridden on the command line (hydra.launcher.partition=gpu ...); the
# plugin's other fields (qos, constraint, gres, mem_per_gpu, setup, additional_parameters, ...)
# keep the plugin's defaults. The submitting command waits for the array and reports each job.
defaults:
  - submitit_slurm
  - _self_

name: copilot-bench
# Wall-clock limit of each job, minutes (a CPU-protocol training takes ~5-20 min, a paper-protocol one hours).
timeout_min: 240
nodes: 1
# One task per node: the job runs one copilot-bench command; DDP inside it comes from trainer.devices.
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 64
partition: null
account: null
# At most this many tasks of the array run at once.
array_parallelism: 16
# Job logs and pickles, one folder per job, inside the sweep folder (runs/multirun by default).
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
