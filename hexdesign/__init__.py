"""hexdesign: task-specific multirotor design optimization guided by learned closed-loop performance."""

__version__ = "0.1.0"
