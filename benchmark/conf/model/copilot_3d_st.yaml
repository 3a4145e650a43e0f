name: copilot_3d_st
views: all
modality: rgb
map: true
size: null  # the protocol's size (train/eval fill it in); cpu when built directly
options: {}
init: null  # a pretrained checkpoint to start from (docs/adapters.md, "Pretrained weights")
