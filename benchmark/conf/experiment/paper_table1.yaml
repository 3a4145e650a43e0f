# @package _global_
# The trainings behind the paper's Table 1 (comparison with baselines), on both splits,
# plus the `prior` floor row. All variants predict maps (multi-task), RGB input. Ordered
# so the paper's model and the root-view baselines finish first.
experiment:
  name: paper_table1
  splits: [unseen_motions, unseen_scenes]
  runs:
    - {model: prior, views: all}
    - {model: copilot_4d_stv_full, views: all}
    - {model: copilot_3d_st, views: root}
    - {model: time2col, views: root}
    - {model: copilot_3d_st, views: all}
    - {model: copilot_4d_stv_div, views: all}
