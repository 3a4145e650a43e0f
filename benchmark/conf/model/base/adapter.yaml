# What every shipped model config shares. A model, benchmark/conf/model/<name>.yaml, extends this
# file (its defaults list), sets name and whatever differs. Keys: benchmark.registry.CONFIG_KEYS.
name: ???
views: all
modality: rgb
map: true
size: null  # the protocol's size (train/eval fill it in); cpu when built directly
options: {}
init: null  # a pretrained checkpoint to start from (docs/adapters.md, "Pretrained weights")
