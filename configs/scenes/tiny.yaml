# Tiny dataset for tests (and the pytest plugin's fixtures): one small room, 40x32 images, a few frames.
name: tiny
seed: 0
scene:
  kind: indoor
  indoor: {rooms: 1, size_min: [4.0, 3.5, 2.5], size_max: [4.5, 4.0, 2.6], furniture_per_room: 4}
  textures: {px_per_m: 32, max_size: 256}
camera: {width: 40, height: 32, fov_y_deg: 60}
trajectory:
  train: {sequences: 2, frames: 6}
  test: {sequences: 1, frames: 4}
  speed_mps: 0.4
