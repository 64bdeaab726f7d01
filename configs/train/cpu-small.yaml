# A useful run in 30 minutes on 2 CPU cores: 120x160 input, 0.61M-parameter network
# (width 12, 0.19 s/step measured), 2 x 8 batches. Departures from the paper (documented in
# docs/RESULTS.md): lr 3e-4 with cosine decay, no weight decay, relative terms averaged over
# pairs (not summed), pose terms warmed up over 300 steps, rotation augmentation +-10 deg.
steps: 8000
image_height: 120
sequences_per_batch: 2
frames_per_sequence: 8
width: 12
lr: 3.0e-4
lr_schedule: cosine
weight_decay: 0.0
rotation_deg: 10.0
colour_jitter: 0.1
losses: {relative_reduction: mean, pose_warmup_steps: 300}
log_every: 20
ckpt_every: 500
eval_every: 500
