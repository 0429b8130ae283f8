"""uavmission: multi-drone coverage missions from a field.

The pipeline (one module a stage):

    field -> geo -> grid -> tour -> detour -> assign -> planners -> export / dispatch
"""

__version__ = "0.1.0"
