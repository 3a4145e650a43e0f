defaults:
  - base/adapter@_here_
  - _self_
name: copilot_3d_st
