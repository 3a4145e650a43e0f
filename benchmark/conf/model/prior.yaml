name: prior
views: all
modality: rgb
map: true
size: null  # the protocol's size (train/eval fill it in); cpu when built directly
options: {}
init: null  # the prior is not trained and takes no weights
