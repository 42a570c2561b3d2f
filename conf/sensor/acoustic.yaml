# 6-microphone circular array: broadband delay-and-sum (steered response power).
acoustic:
  plugin: acoustic
