# indoor.yaml as it was before config version 2 (the look the sweeps' reports in docs/results
# measured): the sweeps written before it keep their identity and their folders resume.
# Default indoor scene: a 6-8 m room with furniture, 7Scenes-like walking sequences.
name: indoor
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
