# The most accurate preset found for 2 CPU cores within 30 minutes (issue 32, docs/RESULTS.md):
# cpu-frozen (the shipped pretrained encoder frozen, its last residual block adapted, features
# buffered under 8 augmentations per frame; all the paper's losses over 2 x 8 batches) with exact
# augmentation labels (a rotated cell's label is the 3D point its own ray sees, not the nearest
# cell's: those were 6.8 cm off at +-10 deg) and a longer schedule. It wants many mapping frames:
# on a held-out room 16 x 100 training frames gave 0.16 m where 4 x 100 gave 0.20 m, and 32 x 100
# no more at these 10000 steps (render them: `--set trajectory.train.sequences=16`). Departures
# from the paper: a pretrained, frozen encoder (width 16, batch norm), cosine lr 3e-3, no weight
# decay, relative terms averaged, pose warm-up, EMA evaluation, rotation +-10 deg, exact
# augmentation labels. With sparse labels (`sparsity=count:15`) its weight head can saturate at
# 1.0 in the first 100 steps for good (1 of 2 seeds), weighted Kabsch then being uniform; the
# paper's weight decay (`--set weight_decay=5e-4`) kept the weights alive (docs/RESULTS.md).
steps: 10000
image_height: 120
sequences_per_batch: 2
frames_per_sequence: 8
frame_step: 2
width: 16
norm: batch
encoder: pretrained
buffer_augmentations: 8
adapt_blocks: 1
augment_labels: exact
lr: 3.0e-3
lr_schedule: cosine
weight_decay: 0.0
rotation_deg: 10.0
colour_jitter: 0.1
ema_decay: 0.99
losses: {relative_reduction: mean, pose_warmup_steps: 500}
log_every: 50
ckpt_every: 1000
eval_every: 1000
