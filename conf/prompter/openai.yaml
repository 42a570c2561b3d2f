# GPT-4o names the objects per sensor (pip install 'omnivla[openai]'; key in $OPENAI_API_KEY).
plugin: openai
model: gpt-4o
sensors: [thermal, mmwave, acoustic]
timeout_s: 20.0
max_retries: 3
backoff_s: 1.0
max_phrases: 4
image_side: 512
