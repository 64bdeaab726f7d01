# Per-scene training on the shipped pretrained encoder, frozen (issue 21): the encoder's
# features of every training frame are computed once under 8 augmentations each (rotation
# +-10 deg, colour jitter) and the three heads (coordinates, depth, weights) train on them with
# all the paper's losses: L3D, LD, the weighted-Kabsch pose and the along / across relative
# terms over 2 x 8 batches. The encoder's last residual block trains with them (adapt_blocks: 1,
# from its pretrained weights; the buffer holds the features before it): 0.21 m against 0.29 m
# with the heads alone after 6000 steps on the default room (docs/RESULTS.md). width / norm are
# the encoder's (16, batch). Departures from the paper as in cpu-small (cosine lr, no weight
# decay, relative terms averaged, pose warm-up, EMA evaluation).
steps: 6000
image_height: 120
sequences_per_batch: 2
frames_per_sequence: 8
frame_step: 2
width: 16
norm: batch
encoder: pretrained
buffer_augmentations: 8
adapt_blocks: 1
lr: 3.0e-3
lr_schedule: cosine
weight_decay: 0.0
rotation_deg: 10.0
colour_jitter: 0.1
ema_decay: 0.99
losses: {relative_reduction: mean, pose_warmup_steps: 500}
log_every: 50
ckpt_every: 1000
eval_every: 500
