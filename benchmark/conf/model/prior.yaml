# init stays null: the prior is not trained and takes no weights.
defaults:
  - base/adapter@_here_
  - _self_
name: prior
