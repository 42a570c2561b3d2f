# Your own LeRobotDataset (v3): a hub repo id, or a local copy with data.root=/path/to/dataset.
# It must carry the raw stream of every configured sensor (observation.sensors.<name>) and the RGB camera.
kind: lerobot
repo_id: ???
root: null
revision: null
dir: data
rgb_key: observation.images.top
val_fraction: 0.1
