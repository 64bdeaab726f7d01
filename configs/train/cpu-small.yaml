# A useful run in 30 minutes on 2 CPU cores: 120x160 input, 0.61M-parameter network
# (width 12), 2 x 8 batches. Departures from the paper (documented in docs/RESULTS.md):
# batch normalisation, lr 1e-3 with cosine decay, no weight decay, frames 2 apart in each
# sequence, relative terms averaged over pairs (not summed), pose terms warmed up over 500
# steps, rotation augmentation +-10 deg, and evaluation with an exponential moving average of
# the weights (decay 0.999): without it the test error swung 0.29-0.36 m over the last 2000
# steps. Without normalisation, L3D barely moved in 1500 steps.
steps: 8000
image_height: 120
sequences_per_batch: 2
frames_per_sequence: 8
width: 12
norm: batch
frame_step: 2
lr: 1.0e-3
lr_schedule: cosine
weight_decay: 0.0
rotation_deg: 10.0
colour_jitter: 0.1
ema_decay: 0.999
losses: {relative_reduction: mean, pose_warmup_steps: 500}
log_every: 20
ckpt_every: 500
eval_every: 500
