# Grounded SAM 2 (paper III-B): Grounding DINO boxes the phrases, SAM 2 masks the boxes.
# detector: tiny | base | a hub id | a local folder; sam: tiny | small | base-plus | large | hub id | folder.
# Offline, point both at local copies: `hf download IDEA-Research/grounding-dino-tiny --local-dir DIR`.
plugin: grounded_sam2
detector: tiny
sam: tiny
box_threshold: 0.35    # a box is kept when its best phrase token reaches this
text_threshold: 0.25   # ... and every token of that phrase reaches this (the whole phrase, not one word)
nms_iou: 0.5
max_objects: 5
min_region_px: 0      # drop mask regions smaller than this (pixels)
dilate_px: 0          # grow the union mask (pixels)
# Detect every N frames; in between masks follow the objects (tracker: flow = median optical flow, or hold).
# N > 1 needs frames in order (precompute, live inference), never shuffled training samples.
detection_period: 1
tracker: flow
batch_size: 8
device: auto          # cuda when available
dtype: auto           # bfloat16 on GPU, float32 on CPU
