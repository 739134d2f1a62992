# wandb through TorchRL's WandbLogger: offline by default (no account, network or prompt);
# logger.mode=online to sync. CSV metrics are always written to the run directory too.
backend: wandb
project: mammrl
group: null               # e.g. the sweep name
job_type: train
name: null                # default: <algo>-<scene>-seed<seed>
mode: offline
