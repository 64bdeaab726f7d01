# The README's main command (make demo): a small furnished room at 160x120, enough frames for
# the frozen pretrained encoder's heads to localize to decimetres in a couple of minutes.
version: 2  # surfaces with detail, clutter, varied lights (version 1: the look of older configs)
name: demo
seed: 7
scene:
  kind: indoor
  indoor: {rooms: 1, size_min: [4.5, 4.0, 2.6], size_max: [5.0, 4.5, 2.7], furniture_per_room: 5}
  textures: {px_per_m: 48, max_size: 512}
camera: {width: 160, height: 120, fov_y_deg: 60}
trajectory:
  train: {sequences: 2, frames: 60}
  test: {sequences: 1, frames: 30}
  speed_mps: 0.3
