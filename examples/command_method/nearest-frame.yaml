# A command method stanza (simscenes/bench/methods/command.py): the example relocalizer of this
# folder through `simscenes ablate SWEEP --methods scr-paper,examples/command_method/nearest-frame.yaml`.
name: nearest-frame
layout: simscenes
fit: "{python} nearest_frame.py fit --data {data} --run {run}"
localize: "{python} nearest_frame.py localize --data {data} --run {run} --out {poses}"
cwd: .
uses_labels: false
timeout_s: 600
