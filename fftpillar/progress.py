"""Progress of a slide on the terminal: a tqdm bar, plain lines, or nothing.

:class:`Progress` is called with each :class:`~fftpillar.sliding.Increment`; the
command line makes one per run (:mod:`fftpillar.commands`, a bar on a terminal),
and :func:`fftpillar.slide` one when asked (``progress=True``).  It writes to
``sys.stderr`` (or the stream given), never to stdout.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time

__all__ = ["Progress", "MODES", "reporting"]

#: Display modes of :class:`Progress`.
MODES = ("bar", "lines", "none")


class Progress:
    """Progress of a run: a tqdm bar, plain lines, or nothing.

    Parameters
    ----------
    total : int
        Number of increments of the whole run.
    initial : int
        Increments already done (resumed runs).
    mode : {"bar", "lines", "none"}
    stream : file, optional
        Where to write (default ``sys.stderr``).
    """

    def __init__(self, total: int, initial: int = 0, *, mode: str = "lines", stream=None):
        if mode not in MODES:
            raise ValueError(f"mode: got {mode!r}; expected one of {list(MODES)}")
        self.mode = mode
        self.stream = sys.stderr if stream is None else stream
        self._bar = None
        self.start(total, initial)

    def start(self, total: int, initial: int = 0) -> None:
        """(Re)start counting: ``total`` increments, ``initial`` of them done."""
        self.total, self.done, self.start_done = int(total), int(initial), int(initial)
        self.t0 = time.perf_counter()
        self._first = None               # (time, done) after this session's first increment
        self._last_print = -math.inf
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self.mode == "bar" and self.total > 0:
            from tqdm import tqdm
            # tqdm's own estimate would count the first increment; ours (eta()) not
            self._bar = tqdm(total=self.total, initial=self.done, unit="inc",
                             file=self.stream, dynamic_ncols=True, desc="sliding",
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                                        "{n_fmt}/{total_fmt} [{elapsed}{postfix}]")

    def eta(self, now: float) -> float:
        """Seconds left, from the rate of the increments after this session's
        first one (NaN until there is one): the first increment also relaxes the
        start from rest and, on the first run, compiles and plans, so counting
        it inflated the first estimate 7x (issue 23)."""
        if self._first is None:
            return math.nan
        t1, done1 = self._first
        if self.done <= done1 or now <= t1:
            return math.nan
        return (self.total - self.done) * (now - t1) / (self.done - done1)

    @staticmethod
    def auto(total, initial=0, *, quiet=False, stream=None) -> "Progress":
        """Bar on a terminal, lines otherwise, nothing when ``quiet``."""
        stream = sys.stderr if stream is None else stream
        if quiet:
            mode = "none"
        elif hasattr(stream, "isatty") and stream.isatty():
            mode = "bar"
        else:
            mode = "lines"
        return Progress(total, initial, mode=mode, stream=stream)

    def note(self, text: str) -> None:
        """A one-line message (phases such as building the model)."""
        if self.mode == "none":
            return
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def __call__(self, inc) -> None:
        self.done = inc.index + 1
        now = time.perf_counter()
        if self._first is None:
            self._first = (now, self.done)
        if self.mode == "none":
            return
        flag = "" if inc.converged else " NOT CONVERGED"
        if not inc.converged:
            self.note(f"warning: increment {inc.index} (Y={inc.drive:.6g} m) did not "
                      f"converge: {inc.message}")
        eta = self.eta(now)
        eta_text = "eta ?" if math.isnan(eta) else f"eta {eta:.1f} s"
        if self._bar is not None:
            self._bar.set_postfix_str(f"{eta_text}, it={inc.iterations} "
                                      f"tau={inc.shear_stress:.4g} Pa{flag}", refresh=False)
            self._bar.update(self.done - self._bar.n)
            return
        step = max(1, self.total // 20)
        if (now - self._last_print >= 10.0 or self.done == self.total
                or inc.index % step == 0 or not inc.converged):
            self._last_print = now
            elapsed = now - self.t0
            print(f"increment {inc.index}/{self.total - 1}  Y={inc.drive:.6g} m  "
                  f"tau={inc.shear_stress:.6g} Pa  iterations={inc.iterations}  "
                  f"residual={inc.residual:.3g} N  elapsed {elapsed:.1f} s  "
                  f"{eta_text}{flag}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


@contextlib.contextmanager
def reporting(total: int, callback=None, *, show: bool = False):
    """The ``callback`` of :func:`fftpillar.sliding.collect` for an API slide.

    With ``show`` (the ``progress`` argument of :func:`fftpillar.slide` and
    :func:`fftpillar.slide_at_normal_stress`), each increment goes to a tqdm bar of
    ``total`` increments on ``sys.stderr`` (restarted when a new slide begins at
    increment 0: the trials of a load-control search), then to ``callback``;
    without, ``callback`` itself.  The bar is closed when the block ends.

    Raises
    ------
    ValueError
        If ``show`` is not a bool.
    """
    if not isinstance(show, bool):
        raise ValueError(f"progress: got {show!r}; expected True or False")
    if not show:
        yield callback
        return
    bar = Progress(total, mode="bar")

    def report(inc):
        if inc.index == 0 and bar.done > 0:       # the next slide of a search
            bar.start(total)
        bar(inc)
        if callback is not None:
            callback(inc)
    try:
        yield report
    finally:
        bar.close()
