"""fftpillar: frictional sliding of interdigitated micropillar arrays."""
__version__ = "0.1.0"
