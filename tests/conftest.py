"""Suite-wide settings: which test modules share one expensive session resource under xdist.

Some resources are built once per session and shared by the xdist workers behind a file lock
(the docs site of ``test_docs_build.built_site``, the two ``designkit report --quick`` runs of
``test_report.quick_reports``).  Under ``--dist load`` the modules that use one resource land
on different workers, and the second worker then waits on the lock for the whole build — one of
the two cores idle for minutes.  Each such family of modules is put into one ``xdist_group``
here, and ``pyproject.toml`` runs the suite with ``--dist loadgroup``, so one worker builds and
uses the resource while the other runs the rest of the suite.
"""

from __future__ import annotations

from pathlib import Path

import pytest

#: module file name → the xdist group of the shared session resource it uses
SHARED_RESOURCE_GROUPS = {
    "test_docs_build.py": "docs-site",
    "test_docs_browser.py": "docs-site",
    "test_report.py": "quick-report",
    "test_report_browser.py": "quick-report",
    "test_docs_doctest.py": "quick-report",
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test of a resource-sharing module with its ``xdist_group``."""
    for item in items:
        group = SHARED_RESOURCE_GROUPS.get(Path(str(item.fspath)).name)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
