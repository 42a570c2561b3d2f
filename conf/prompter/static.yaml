# Object phrases per sensor, as the VLM would name them for the paper's tasks.
plugin: static
phrases:
  thermal: [drink can]
  mmwave: [cardboard box]
  acoustic: [cloth]
default: [object]
