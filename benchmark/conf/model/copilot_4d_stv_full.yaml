defaults:
  - base/adapter@_here_
  - _self_
name: copilot_4d_stv_full
