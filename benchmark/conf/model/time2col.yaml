defaults:
  - base/adapter@_here_
  - _self_
name: time2col
views: root  # Time2Col reads the root view only
