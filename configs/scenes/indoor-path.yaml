# The default indoor scene, path traced (mitsuba): real shadows and interreflections, a ceiling
# lamp and a window per room; lamps dimmed or off per sequence, daylight by time of day.
version: 2  # surfaces with detail, clutter, varied lights (version 1: the look of older configs)
name: indoor-path
seed: 0
scene:
  kind: indoor
  indoor: {rooms: 1, size_min: [6.0, 5.0, 2.8], size_max: [8.0, 6.0, 3.0], furniture_per_room: 8}
  textures: {style: rich, px_per_m: 64, max_size: 1024}
camera: {width: 160, height: 120, fov_y_deg: 60}
trajectory:
  train: {sequences: 4, frames: 200}
  test: {sequences: 2, frames: 100}
  speed_mps: 0.3
  fps: 10
render:
  renderer: path
  path: {spp: 32, max_depth: 5, lamp_dimming: [0.3, 1.0], lamps_off_probability: 0.25}
  sensor: {noise_std: 0.01, exposure_jitter_ev: 0.3}
