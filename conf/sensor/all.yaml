# All three sensors at once: one sensor image and one projector each.
defaults:
  - thermal
  - mmwave
  - acoustic
