"""Every console example's copy text runs as pasted, a page's in order, in a fresh process.

Beside tests/test_docs_site.py (whose helpers it uses) rather than in it: the browser tests
there run on one xdist worker for minutes, and these 120-odd fresh interpreters need no
browser, so they run on the other worker.
"""

from __future__ import annotations

import json
import os

import pytest
from _children import run_scripts
from test_docs_site import _COPY_RUNNER, ROOT, _pages, copy_texts

# built_site: tests/conftest.py (the one site of the test run, shared with the browser tests)


def test_copy_texts_run_in_a_fresh_interpreter(built_site, tmp_path):
    """Every console example's copy text, a page's in order, in a process of its own a page
    (one fresh interpreter imports the package once and forks one: ``_children.run_scripts``).

    A block whose page shows a traceback must raise that exception; any other
    must run. 23 copy texts once lost their indentation (IndentationError).
    """
    site, _ = built_site
    runner = tmp_path / "run_copies.py"
    runner.write_text(_COPY_RUNNER, encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    problems, n_blocks, jobs = [], 0, {}
    for page in _pages(site):
        blocks = copy_texts((site / page).read_text(encoding="utf-8"))
        if not blocks:
            continue
        n_blocks += len(blocks)
        data = tmp_path / (page.replace("/", "_") + ".json")
        data.write_text(json.dumps(blocks), encoding="utf-8")
        cwd = tmp_path / (page.replace("/", "_") + ".cwd")
        cwd.mkdir()
        jobs[page] = ([runner, data], cwd)
    n_pages = len(jobs)
    for page, (code, stdout, stderr) in zip(jobs, run_scripts(list(jobs.values()), tmp_path,
                                                              env=env)):
        if code != 0 or not stdout.strip():
            problems.append(f"[{page}] the runner failed ({code}): {stderr[-800:]}")
            continue
        problems += [f"[{page}] {b}" for b in json.loads(stdout.strip().splitlines()[-1])]
    print(f"copy texts: {n_blocks} on {n_pages} pages, {len(problems)} problem(s)")
    assert n_blocks > 100, f"only {n_blocks} console examples found"
    assert not problems, "\n".join(problems[:30])


def test_copy_texts_check_catches_lost_indentation():
    """The runner reports an example whose indentation was stripped."""
    import html as html_lib

    page = ('<div class="highlight" data-copy="for i in (1, 2):\n'
            'print(i)"><pre><span class="gp">&gt;&gt;&gt; </span>x</pre>')
    blocks = copy_texts(page)
    assert blocks == [("for i in (1, 2):\nprint(i)", None)]
    code = html_lib.unescape(blocks[0][0])
    with pytest.raises(IndentationError):
        compile(code, "<copy>", "exec")
