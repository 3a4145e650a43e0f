# @package _global_
# The trainings behind the paper's Table 2 (ablation: views x map, and depth). The root
# rows are the paper's "Root 3D ST" model (its numbers coincide with Table 1's); the
# multi-view rows are the full 4D STV model. Runs shared with Table 1 are reused.
experiment:
  name: paper_table2
  splits: [unseen_motions, unseen_scenes]
  runs:
    - {model: prior, views: all}
    - {model: copilot_3d_st, views: root, map: true}
    - {model: copilot_4d_stv_full, views: all, map: true}
    - {model: copilot_4d_stv_full, views: all, map: false}
    - {model: copilot_3d_st, views: root, map: false}
    - {model: copilot_4d_stv_full, views: all, modality: depth, map: true}
