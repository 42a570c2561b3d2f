"""Built-in OmniVLA plugins, installed as the ``omnivla_plugins`` package.

Every module below this package is imported by :func:`omnivla.registry.load_plugins`; a module registers its
classes with the registry decorators. Adding a sensor is one file here plus one YAML in conf/sensor/.
"""
