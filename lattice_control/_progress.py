"""Progress for long analyses: tqdm bars, shown where a person is watching.

``tqdm.auto`` draws a notebook widget in Jupyter (a text bar when ipywidgets is missing) and
a text bar in a terminal.  By default a bar is shown only in an interactive session (a
Jupyter kernel, or a terminal on stderr), so scripts, CI logs and piped output stay quiet;
``progress=True`` forces it, ``progress=False`` silences it, and a callable
``progress(done, total)`` receives the counts instead.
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
