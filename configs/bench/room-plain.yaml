# Frozen from config 'room-plain' (digest db150802ed49) by `simscenes export-scene`.
name: room-plain-frozen
seed: 102
scene:
  kind: mesh
  mesh:
    path: ../../assets/simscenes-bench-v1/room-plain/scene.glb
    sha256: 8a2ea3c2ee9bfaae7f0607806048d7dcdba678ed75d1f84d5cf522d6891d0f2f
    up_axis: y
    floor_z: 0.0
    enclosed: true
  textures:
    style: plain
    px_per_m: 32.0
    max_size: 256
    repeat_tile_m: 0.5
camera:
  width: 160
  height: 120
  fov_y_deg: 60.0
  fx: null
  fy: null
  cx: null
  cy: null
  znear: 0.05
  zfar: 1000.0
trajectory:
  speed_mps: 0.3
  fps: 10.0
  frame_step: 1
  height_range:
  - 1.2
  - 1.8
  pitch_range_deg:
  - -15.0
  - 10.0
  yaw_offset_deg: 60.0
  jitter_deg: 0.5
  jitter_m: 0.005
  min_clearance_m: 0.4
  min_view_depth_m: 0.3
  test_stray_m: 0.25
  test_stray_deg: 8.0
  max_attempts: 200
  from:
    train:
    - ../../assets/simscenes-bench-v1/room-plain/trajectories/train/seq-00.tum
    - ../../assets/simscenes-bench-v1/room-plain/trajectories/train/seq-01.tum
    - ../../assets/simscenes-bench-v1/room-plain/trajectories/train/seq-02.tum
    - ../../assets/simscenes-bench-v1/room-plain/trajectories/train/seq-03.tum
    test:
    - ../../assets/simscenes-bench-v1/room-plain/trajectories/test/seq-00.tum
    - ../../assets/simscenes-bench-v1/room-plain/trajectories/test/seq-01.tum
    train_sha256:
    - dd0b54629ec229223adf7807e5ff8bab063527fdd66972c8a736886165b12285
    - 7e901299fc0f71c12a5586161ef05c487c286625cf76d9c64f6510fe3610f81b
    - 4fac55e26f01c9ba467e97305625147231e9cad2c8412a212f8d20cf5a4b946b
    - 17813ee77a041ede339a5e99e7cbb1bd37339f5bda2a5b1eb23e490c71d0bd23
    test_sha256:
    - 98be3a1f62ba1d00e36c26e880ffa75cb5f121e2be07334b8ca7b76af3c1f337
    - 4b71afb52c9df5fec4504c1f108eb47a8f3b13b0ab018546cef8de751a93d1df
occluders:
  count: 0
  kinds:
  - person
  - box
  size_range:
  - 0.5
  - 1.8
  speed_range:
  - 0.3
  - 1.2
  motion: waypoints
  splits: test
  coverage_target: null
  coverage_tolerance: 0.05
render:
  renderer: raster
  ambient: 0.35
  mitsuba_variant: auto
  path:
    spp: 16
    max_depth: 5
    exposure_ev: 0.0
    sun_intensity: 3.0
    sky_intensity: 1.0
    lamp_intensity: 60.0
    lamp_dimming:
    - 1.0
    - 1.0
    lamps_off_probability: 0.0
    window_intensity: 15.0
  sensor:
    noise_std: 0.0
    exposure_jitter_ev: 0.0
    motion_blur: 0.0
    motion_blur_samples: 4
