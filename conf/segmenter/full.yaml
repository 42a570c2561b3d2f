# Mask everything: the sensor image replaces the RGB image.
plugin: full
