# Masks from the data (the simulator's per-object segmentation).
plugin: oracle
labels_key: observation.object_labels
