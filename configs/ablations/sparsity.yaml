# Paper Table I question: does the constraint network learn from very sparse 3D labels where
# coordinate-only training fails? Labelled share of the stride-8 output grid x training variant.
name: sparsity
scene: ../scenes/indoor-v1.yaml
train: ../train/cpu-small.yaml
axis_label: labelled cells of the stride-8 grid (%)
seeds: [0, 1, 2]
settings:
  - {name: dense, value: 100, train: {sparsity: dense}}
  - {name: "10pct", value: 10, train: {sparsity: "fraction:0.1"}}
  - {name: "1pct", value: 1, train: {sparsity: "fraction:0.01"}}
  - {name: count15, value: 5, train: {sparsity: "count:15"}}  # 15 of the 300 cells at cpu size (120x160); 0.3% at paper size
variants:
  - {name: baseline-pnp, train: {losses: {ld: 0, pose: 0, along: 0, across: 0}}, estimators: [pnp-ransac]}
  - {name: baseline-rigid, train: {losses: {pose: 0, along: 0, across: 0}, weights_head: uniform}, estimators: [kabsch-uniform]}
  - {name: plus-pose, train: {losses: {along: 0, across: 0}}, estimators: [kabsch-weighted]}
  - {name: plus-along, train: {losses: {across: 0}}, estimators: [kabsch-weighted]}
  - {name: full, estimators: [kabsch-weighted]}
# ema_decay 0: cpu-small's weight average lags too much for 1500-3000-step runs.
sizes:
  quick:  # 96x80: 120 stride-8 cells, so fraction:0.01 still labels one cell per frame
    seeds: [0]
    dataset: {camera: {width: 96, height: 80}, scene: {indoor: {size_min: [4.0, 3.5, 2.5], size_max: [4.5, 4.0, 2.6], furniture_per_room: 3}, textures: {px_per_m: 32, max_size: 256}},
              trajectory: {train: {sequences: 2, frames: 8}, test: {sequences: 1, frames: 4}, speed_mps: 0.4}}
    train: {ema_decay: 0, steps: 6, image_height: 80, width: 4, frame_step: 1, frames_per_sequence: 4, ckpt_every: 6, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:  # 20 cells x 1 seed x 1500 steps (0.2 s/step measured) ~ 1.8 h on 2 cores; 3 seeds = 3x
    seeds: [0]
    dataset: {trajectory: {train: {sequences: 4, frames: 100}, test: {sequences: 2, frames: 50}}}
    train: {ema_decay: 0, steps: 1500, eval_every: 0}
  paper:
    dataset: {camera: {width: 640, height: 480}}
    train: {ema_decay: 0, steps: 100000, image_height: 480, width: 32, norm: none, frame_step: 1, lr: 1.0e-4, weight_decay: 5.0e-4, rotation_deg: 30.0,
            lr_schedule: constant, losses: {relative_reduction: sum, pose_warmup_steps: 0}, eval_every: 0}
