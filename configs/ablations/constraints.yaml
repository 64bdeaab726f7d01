# Paper Sec. V-B question: which shape of the constraint network helps at 1% labels?
# K sequences x N frames per batch (16 frames each): along-only, the paper's 2x8, 4x4, across-only.
name: constraints
scene: ../scenes/indoor-v1.yaml
train: ../train/cpu-small.yaml
axis_label: sequences per batch K (N = 16 / K)
seeds: [0, 1, 2]
settings:
  - {name: K1xN16, value: 1, train: {sequences_per_batch: 1, frames_per_sequence: 16}}
  - {name: K2xN8, value: 2, train: {sequences_per_batch: 2, frames_per_sequence: 8}}
  - {name: K4xN4, value: 4, train: {sequences_per_batch: 4, frames_per_sequence: 4}}
  - {name: K16xN1, value: 16, train: {sequences_per_batch: 16, frames_per_sequence: 1}}
variants:
  - {name: full-1pct, train: {sparsity: "fraction:0.01"}, estimators: [kabsch-weighted]}
# ema_decay 0: cpu-small's weight average lags too much for 1500-3000-step runs.
sizes:
  quick:  # 96x80: 120 stride-8 cells, so fraction:0.01 still labels one cell per frame
    seeds: [0]
    dataset: {camera: {width: 96, height: 80}, scene: {indoor: {size_min: [5.0, 4.5, 2.5], size_max: [5.5, 5.0, 2.6], furniture_per_room: 2}, textures: {px_per_m: 32, max_size: 256}},
              trajectory: {train: {sequences: 16, frames: 16}, test: {sequences: 1, frames: 4}, speed_mps: 0.3}}
    train: {ema_decay: 0, steps: 4, image_height: 80, width: 4, frame_step: 1, ckpt_every: 4, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:  # 4 settings x 3 seeds x 1500 steps ~ 1.1 h on 2 cores
    seeds: [0, 1, 2]
    dataset: {trajectory: {train: {sequences: 16, frames: 50}, test: {sequences: 2, frames: 50}}}
    train: {ema_decay: 0, steps: 1500, eval_every: 0}
  paper:
    dataset: {camera: {width: 640, height: 480}, trajectory: {train: {sequences: 16, frames: 200}}}
    train: {ema_decay: 0, steps: 100000, image_height: 480, width: 32, norm: none, frame_step: 1, lr: 1.0e-4, weight_decay: 5.0e-4, rotation_deg: 30.0,
            lr_schedule: constant, losses: {relative_reduction: sum, pose_warmup_steps: 0}, eval_every: 0}
