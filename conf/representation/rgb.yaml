# VLA-RGB: the RGB camera(s) only.
mode: rgb
