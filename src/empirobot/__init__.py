"""empirobot: a learning pick-and-place robot after "Empirical Control Strategy for Learning
Industrial Robot" (FME Transactions): camera -> binary image -> features and 80x80 patterns ->
ART-1 identification -> backprop nets to joint angles -> empirical control that learns from
its own successes and failures.

Importing the package does no work; the sub-packages are imported where they are used.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
