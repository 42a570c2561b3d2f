"""Drivers for the paper's sensor hardware: each reads a device and returns frames in the native format the
sensor plugin of the same name preprocesses (docs/ARCHITECTURE.md, "Sensors")."""
