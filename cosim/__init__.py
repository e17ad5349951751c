"""cosim: co-simulation of a robot leg driven by mono- and biarticular artificial muscles."""

__version__ = "0.1.0"
