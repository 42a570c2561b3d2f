# Live inference: the openai prompter refreshed in a background thread; phrases never block the loop.
plugin: refreshing
period_s: 10.0
initial:
  thermal: [drink can]
  mmwave: [cardboard box]
  acoustic: [cloth]
inner:
  plugin: openai
  model: gpt-4o
  sensors: [thermal, mmwave, acoustic]
