# The same relocalizer reading the COLMAP layout (`layout: colmap`): {data} is a COLMAP model of
# the training split (images/, sparse/0/) for fit, and images/ with hloc's
# queries_with_intrinsics.txt for localize. Run by the tests beside the simscenes-layout one.
name: nearest-frame-colmap
layout: colmap
fit: "{python} nearest_frame.py fit --data {data} --run {run} --layout colmap"
localize: "{python} nearest_frame.py localize --data {data} --run {run} --out {poses} --layout colmap"
cwd: .
uses_labels: false
timeout_s: 600
