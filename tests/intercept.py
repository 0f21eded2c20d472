"""A solver stand-in for tests that inject failures into a slide's relaxations."""


class Intercepted:
    """Looks like the Solver ``real`` (its options, defaults, ...) to the driver, but
    its calls go to ``call(force_fn, x0, **kw)``; ``__wrapped__`` is ``real``."""

    def __init__(self, real, call):
        self.__wrapped__ = real
        self._call = call

    def __getattr__(self, name):
        return getattr(self.__wrapped__, name)

    def __call__(self, force_fn, x0, **kw):
        return self._call(force_fn, x0, **kw)
