"""The README's Jupyter example runs, and what its comments claim is what the package returns."""

import pathlib
import re

import numpy as np
import pytest

README = pathlib.Path(__file__).resolve().parents[1] / 'README.md'


@pytest.mark.skipif(not README.exists(), reason="README.md is not beside the tests")
def test_jupyter_example_runs_and_its_comments_are_true():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    text = README.read_text()
    block = re.search(r"## In Jupyter\n\n```python\n(.*?)```", text, re.S).group(1)
    namespace = {}
    exec(compile(block, str(README), 'exec'), namespace)
    plt.close('all')
    margin, sys = namespace['margin'], namespace['sys']
    assert repr(margin).startswith("StabilityMargin(margin=0.00408491,")
    assert f"{margin:.3g} s^-1, time constant {1 / margin:.0f} s" == \
        '0.00408 s^-1, time constant 245 s'
    # -Re of the rightmost eigenvalue of the dense A, independently.
    assert margin == pytest.approx(-np.linalg.eigvals(sys.A).real.max(), rel=1e-9)
    import lattice_control as lc
    assert float(20 * np.log10(lc.hinfnorm(namespace['formation']))) == pytest.approx(76.96,
                                                                                       abs=5e-3)
    # The follow-up model's step: expm of the A assembled from L (L_v = 0.5 L, tau = 0.2).
    import scipy.linalg as sla
    step, rprv = namespace['step'], namespace['rprv']
    assert step.states.shape == (75, 301) and step.state_labels[50] == 'a[0]'
    L, I, Z = rprv.laplacian.toarray(), np.eye(25), np.zeros((25, 25))
    A = np.block([[Z, I, Z], [Z, Z, I], [-L / 0.2, -0.5 * L / 0.2, -I / 0.2]])
    B = np.vstack([Z, I, Z])[:, 0]
    # x(t) = int_0^t expm(A s) ds B = A^{-1} (expm(A t) - I) B for the unit step on w[0].
    final = np.linalg.solve(A, (sla.expm(30.0 * A) - np.eye(75)) @ B)
    assert np.allclose(step.states[:, -1], final, rtol=0, atol=1e-10)
    # Systems of one shape are numbered in creation order: "formation 26x25 (2)", ...
    assert re.match(r"<FormationStateSpace formation 26x25( \(\d+\))?: 1250 states "
                    r"\[p\[0\.\.624\], v\[0\.\.624\]\], 625 inputs \[w\[0\.\.624\]\] -> ",
                    repr(sys))


def test_layout_names_every_module_once():
    root = pathlib.Path(__file__).resolve().parents[1]
    text = (root / 'README.md').read_text()
    layout = text[text.index('## Layout'):text.index('`tests/` mirror the modules')]
    modules = sorted(path.name for path in (root / 'lattice_control').glob('*.py')
                     if path.name not in ('__init__.py', '__main__.py'))
    for name in modules:
        assert layout.count(f"`{name}`") == 1, name
