"""Notebooks: each runs top to bottom from a clean kernel (committed without outputs), shows
the API calls behind its figures, and the dev extra installs what opens them."""

import pathlib
import re

import pytest

nbformat = pytest.importorskip('nbformat')
nbclient = pytest.importorskip('nbclient')

NOTEBOOKS = sorted((pathlib.Path(__file__).parent.parent / 'notebooks').glob('*.ipynb'))


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 7


@pytest.mark.parametrize('path', NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv('MPLBACKEND', 'Agg')
    notebook = nbformat.read(path, as_version=4)
    assert not any(cell.get('outputs') for cell in notebook.cells if cell.cell_type == 'code')
    client = nbclient.NotebookClient(notebook, timeout=240, kernel_name='python3',
                                     resources={'metadata': {'path': str(tmp_path)}})
    client.execute()
    errors = [output for cell in notebook.cells if cell.cell_type == 'code'
              for output in cell.get('outputs', []) if output.get('output_type') == 'error']
    assert not errors, errors


def _text(path):
    notebook = nbformat.read(path, as_version=4)
    return notebook, '\n'.join(cell.source for cell in notebook.cells)


@pytest.mark.parametrize('path', NOTEBOOKS, ids=lambda p: p.stem)
def test_notebooks_name_no_issue_numbers(path):
    _, text = _text(path)
    assert not re.search(r'\bissues?\s*#?\d+|\(#\d+\)', text, flags=re.IGNORECASE)


@pytest.mark.parametrize('path', [p for p in NOTEBOOKS if p.stem[:2] in
                                  {'01', '02', '03', '04', '05', '06'}], ids=lambda p: p.stem)
def test_study_notebooks_show_the_api_behind_their_figure(path):
    notebook, _ = _text(path)
    code = '\n'.join(cell.source for cell in notebook.cells if cell.cell_type == 'code')
    calls = set(re.findall(r'\blc\.([a-z_0-9]+)\(', code))
    assert len(calls) >= 4, calls
    assert any('API behind the figure' in cell.source for cell in notebook.cells
               if cell.cell_type == 'markdown')


def test_getting_started_explains_the_saturated_margin():
    path = next(p for p in NOTEBOOKS if p.stem.startswith('00'))
    _, text = _text(path)
    assert 'b0/2' in text and 'b0^2/4' in text and 'lambda_min' in text


def test_dev_extra_installs_what_opens_the_notebooks():
    tomllib = pytest.importorskip('tomllib')
    project = pathlib.Path(__file__).parent.parent / 'pyproject.toml'
    dev = tomllib.loads(project.read_text())['project']['optional-dependencies']['dev']
    names = {re.split(r'[<>=!~\[ ]', requirement)[0].lower() for requirement in dev}
    assert names & {'jupyterlab', 'notebook'} and 'nbconvert' in names
    assert {'nbformat', 'nbclient', 'ipykernel'} <= names
