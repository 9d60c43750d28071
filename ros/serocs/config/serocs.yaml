# Private parameters of the serocs node, an example to copy: pass your copy as
#   roslaunch serocs serocs.launch params:=/abs/path/my_serocs.yaml
# Every key of the serocs configuration (docs/serocs.toml) can be set this way: the section is
# the first level, `ssa/d_min` is `ssa.d_min`. They take precedence over the configuration file
# (`config:=`) and give way to `--set` in `args:=`. Unknown keys and wrong types are errors
# that name the parameter.
ssa:
  d_min: 0.2            # minimum robot-human distance, m
ros:
  diagnostics_hz: 2.0   # /diagnostics rate, Hz
  tf_links: serocs      # or robot_state_publisher, when the lab runs its own
human:
  source: sim           # ros: the wrist from human/right_wrist (remap it to your tracker)
