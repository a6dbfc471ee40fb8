"""Progress for long analyses: tqdm bars, shown where a person is watching.

``tqdm.auto`` draws a notebook widget in Jupyter (a text bar when ipywidgets is missing) and
a text bar in a terminal.  By default a bar is shown only in an interactive session (a
Jupyter kernel, or a terminal on stderr), so scripts, CI logs and piped output stay quiet;
``progress=True`` forces it, ``progress=False`` silences it, and a callable
``progress(done, total)`` receives the counts instead.

:func:`progress_bar` serves loops that know their length up front; :func:`reporter` serves
searches that learn it as they go (a multi-shift eigenvalue search, a frequency scan that
refines): one call ``report(done, total)`` per step, the bar opened at the first and closed
when ``done`` reaches ``total``.

Examples
--------
>>> from lattice_control._progress import reporter
>>> seen = []
>>> report = reporter(lambda done, total: seen.append((done, total)), 'shifts')
>>> for k in range(1, 4):
...     report(k, 3)
>>> seen
[(1, 3), (2, 3), (3, 3)]
"""

import sys

__all__ = []


def interactive():
    """Whether someone is watching: a Jupyter kernel, or a terminal on stderr."""
    ipython = sys.modules.get('IPython')
    shell = ipython.get_ipython() if ipython is not None else None
    if shell is not None and getattr(shell, 'kernel', None) is not None:
        return True     # a Jupyter kernel (importing ipykernel alone is no sign of one)
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):   # closed or replaced streams
        return False


def check_progress(progress):
    """Raise TypeError unless `progress` is None, a bool or a callable; return it."""
    if progress is None or isinstance(progress, bool) or callable(progress):
        return progress
    raise TypeError("progress must be None, True, False or a callable progress(done, total), "
                    f"got {progress!r}")


class _Callback:
    def __init__(self, function, total):
        self.function, self.total, self.n = function, total, 0

    def update(self, count=1):
        self.n += count
        self.function(self.n, self.total)

    def set_postfix_str(self, text):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Silent(_Callback):
    def __init__(self, total):
        super().__init__(lambda done, total: None, total)


def progress_bar(total, description, progress=None, *, unit='it', file=None):
    """A context-manager bar with ``update(n)``, ``set_postfix_str(s)`` and ``close()``.

    Parameters
    ----------
    total : int or None
        Expected number of updates (None when unknown).
    description : str
        Shown before the bar.
    progress : None, bool or callable
        None: show when :func:`interactive`; True/False: always/never; a callable
        ``progress(done, total)`` is called after each update instead of drawing.
    unit : str, optional
    file : file-like, optional
        Where the text bar goes (stderr by default).
    """
    if callable(progress):
        return _Callback(progress, total)
    if progress is None:
        progress = interactive()
    if not progress:
        return _Silent(total)
    if file is not None:
        from tqdm import tqdm
        return tqdm(total=total, desc=description, unit=unit, file=file, leave=True)
    import warnings
    from tqdm.auto import tqdm
    with warnings.catch_warnings():
        # Without ipywidgets tqdm.auto falls back to the text bar, warning each time.
        warnings.simplefilter('ignore')
        return tqdm(total=total, desc=description, unit=unit, leave=True)


class _Reporter:
    """``report(done, total=None)``: move the bar to `done`, closing it when ``done >= total``."""

    def __init__(self, progress, description, unit):
        self.progress, self.description, self.unit = progress, description, unit
        self.bar = None

    def __call__(self, done, total=None):
        if self.bar is None:
            self.bar = progress_bar(total, self.description, self.progress, unit=self.unit)
        bar = self.bar
        if total is not None and total != bar.total:
            bar.total = total
        if done > bar.n:
            bar.update(done - bar.n)
        if bar.total is not None and done >= bar.total:
            self.close()

    def close(self):
        """Close the bar (a later call opens a new one)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def reporter(progress, description, *, unit='it'):
    """A callable ``report(done, total=None)`` for loops whose length is learnt on the way.

    Parameters
    ----------
    progress : None, bool or callable
        As in :func:`progress_bar`.
    description : str
        Shown before the bar.
    unit : str, optional

    Returns
    -------
    callable
        ``report(done, total=None)``: `done` steps of `total` (None: unknown, or unchanged)
        are finished; the bar opens at the first call and closes when ``done >= total``
        (``report.close()`` closes it early, e.g. when a search stops before its budget).
    """
    return _Reporter(check_progress(progress), description, unit)
