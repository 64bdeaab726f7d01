# The headline cells of sparsity.yaml (paper Table I): 15 labelled cells per frame vs dense,
# coordinate-only baseline (L3D + LD, uniform-weight Kabsch) vs the full method.
# `--size cpu`: 4 runs x 1500 steps ~ 25 min on 2 cores.
name: sparsity-headline
scene: ../scenes/indoor-v1.yaml
train: ../train/cpu-small.yaml
axis_label: labelled cells of the stride-8 grid (%)
seeds: [0]
settings:
  - {name: dense, value: 100, train: {sparsity: dense}}
  - {name: count15, value: 5, train: {sparsity: "count:15"}}
variants:
  - {name: baseline-rigid, train: {losses: {pose: 0, along: 0, across: 0}, weights_head: uniform}, estimators: [kabsch-uniform]}
  - {name: full, estimators: [kabsch-weighted, kabsch-uniform]}
# ema_decay 0: cpu-small's weight average lags too much for 1500-3000-step runs.
sizes:
  quick:  # 96x80: 120 stride-8 cells
    dataset: {camera: {width: 96, height: 80}, scene: {indoor: {size_min: [4.0, 3.5, 2.5], size_max: [4.5, 4.0, 2.6], furniture_per_room: 3}, textures: {px_per_m: 32, max_size: 256}},
              trajectory: {train: {sequences: 2, frames: 8}, test: {sequences: 1, frames: 4}, speed_mps: 0.4}}
    train: {ema_decay: 0, steps: 6, image_height: 80, width: 4, frame_step: 1, frames_per_sequence: 4, ckpt_every: 6, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:
    seeds: [0]
    dataset: {trajectory: {train: {sequences: 4, frames: 100}, test: {sequences: 2, frames: 50}}}
    train: {ema_decay: 0, steps: 1500, eval_every: 0}
