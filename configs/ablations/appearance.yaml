# Appearance as a controlled axis (config version 2 rooms): every method against the repetition
# of surface patterns, the share of textureless surfaces and the clutter density, beside the
# look of version 1. One setting changes one knob of `scene.appearance` from its default; the
# room's geometry and trajectories stay the same across settings (each surface draws from its
# own stream), so only the look changes. Values are positions on the plot's axis, not amounts.
# `--size cpu`: 8 settings x 3 seeds, one 1500-step training each (~6 min on 2 cores) plus
# sift-pnp's map per dataset.
name: appearance
scene: ../scenes/indoor.yaml
train: ../train/cpu-small.yaml
axis_label: "appearance (0 v1 look, 1 v2 default, 2-3 repetition 0.5 / 1, 4-5 textureless 0.5 / 1, 6-7 clutter 0 / 3)"
seeds: [0, 1, 2]
methods: [scr-paper, sift-pnp]
settings:
  - {name: look-v1, value: 0, dataset: {version: 1}}
  - {name: default, value: 1}
  - {name: repeat-half, value: 2, dataset: {scene: {appearance: {repetition: 0.5}}}}
  - {name: repeat-tiled, value: 3, dataset: {scene: {appearance: {repetition: 1.0}}}}
  - {name: plain-half, value: 4, dataset: {scene: {appearance: {textureless: 0.5}}}}
  - {name: plain-all, value: 5, dataset: {scene: {appearance: {textureless: 1.0}}}}
  - {name: no-clutter, value: 6, dataset: {scene: {appearance: {clutter: 0.0}}}}
  - {name: more-clutter, value: 7, dataset: {scene: {appearance: {clutter: 3.0}}}}
variants:
  - {name: full, estimators: [kabsch-weighted, pnp-ransac]}
# ema_decay 0: cpu-small's weight average lags too much for 1500-step runs.
sizes:
  quick:  # 96x80 (CI smoke)
    seeds: [0]
    dataset: {camera: {width: 96, height: 80}, scene: {indoor: {size_min: [4.0, 3.5, 2.5], size_max: [4.5, 4.0, 2.6], furniture_per_room: 3}, textures: {px_per_m: 32, max_size: 256}},
              trajectory: {train: {sequences: 2, frames: 8}, test: {sequences: 1, frames: 4}, speed_mps: 0.4}}
    train: {ema_decay: 0, steps: 6, image_height: 80, width: 4, frame_step: 1, frames_per_sequence: 4, ckpt_every: 6, eval_every: 0, losses: {pose_warmup_steps: 0}}
  cpu:
    dataset: {trajectory: {train: {sequences: 4, frames: 100}, test: {sequences: 2, frames: 50}}}
    train: {ema_decay: 0, steps: 1500, eval_every: 0}
