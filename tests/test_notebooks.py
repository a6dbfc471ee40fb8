"""Every notebook runs top to bottom from a clean kernel (they are committed without outputs)."""

import pathlib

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
