# Frozen from config 'street' (digest 829f17e7e790) by `simscenes export-scene`.
name: street-frozen
seed: 105
scene:
  kind: mesh
  mesh:
    path: ../../assets/simscenes-bench-v1/street/scene.glb
    sha256: c18b575c7bb609dead1fac1a231b61dfb76db4aad2c4184927cd914ea02777d1
    up_axis: y
    floor_z: 0.0
    enclosed: false
  textures:
    style: rich
    px_per_m: 12.0
    max_size: 256
    repeat_tile_m: 0.5
camera:
  width: 160
  height: 120
  fov_y_deg: 55.0
  fx: null
  fy: null
  cx: null
  cy: null
  znear: 0.05
  zfar: 1000.0
trajectory:
  speed_mps: 1.2
  fps: 5.0
  frame_step: 1
  height_range:
  - 1.5
  - 1.8
  pitch_range_deg:
  - -5.0
  - 15.0
  yaw_offset_deg: 60.0
  jitter_deg: 0.5
  jitter_m: 0.005
  min_clearance_m: 1.0
  min_view_depth_m: 1.0
  test_stray_m: 1.0
  test_stray_deg: 8.0
  max_attempts: 200
  from:
    train:
    - ../../assets/simscenes-bench-v1/street/trajectories/train/seq-00.tum
    - ../../assets/simscenes-bench-v1/street/trajectories/train/seq-01.tum
    - ../../assets/simscenes-bench-v1/street/trajectories/train/seq-02.tum
    - ../../assets/simscenes-bench-v1/street/trajectories/train/seq-03.tum
    test:
    - ../../assets/simscenes-bench-v1/street/trajectories/test/seq-00.tum
    - ../../assets/simscenes-bench-v1/street/trajectories/test/seq-01.tum
    train_sha256:
    - 69f3f12cc56ae0986719e7f0b2d6f47437f399190b303d58fac074add25c0230
    - 950769455869ff77a8326840b0b4c219df3cbc0b2fd753fc19c6c4590f03173f
    - 39ebfedaaf8b544e8f7b18533652ebded801e8627c7903aac0760746aa741ace
    - 4929b165d6f161d3e5df53385166614966a3ab18a1fa2de8dc1847caf809522a
    test_sha256:
    - 5d334ac8509d0fe4345c051ab1fc4585c98f950d23f9ce78af4ea464bbcd68fc
    - c676f3f4a10e3073ca20abb54f7c29dd207d472720bf3ef9bc5d5ef54ba34983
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
