# Tests: seconds on a CPU. Tuned for learning fast, not faithful to the paper.
steps: 150
image_height: 32
sequences_per_batch: 2
frames_per_sequence: 3
width: 8
lr: 3.0e-3
weight_decay: 0.0
rotation_deg: 0.0
colour_jitter: 0.0
losses: {relative_reduction: mean, pose_warmup_steps: 20}
log_every: 10
ckpt_every: 50
