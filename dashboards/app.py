"""The swarmcomm results dashboard: a Streamlit multipage app, one file per page in views/.

platform dashboard [--port 8501] [--tracking-uri URI]

This entry file sets up what every page shares (the store, the sidebar) and the navigation;
`pickers` holds the shared pickers, and the pages read the store only through
`swarmcomm.analysis`. A new page is one file in views/ and one line in `PAGES`.
"""

import sys
from pathlib import Path

import streamlit as st

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # the pages import `pickers`, whatever the working directory
    sys.path.insert(0, str(HERE))

from pickers import client, reference_runs, tracking_uri  # noqa: E402

from swarmcomm.analysis import has_runs  # noqa: E402
from swarmcomm.runs.archive import ArchiveError, import_archive  # noqa: E402
from swarmcomm.runs.paths import reference_dir  # noqa: E402

# title -> (file, url path); the titles are also what old ``?page=TITLE`` links name.
PAGES = {
    "Sweeps": ("views/sweeps.py", "sweeps"),
    "Learning curves": ("views/curves.py", "curves"),
    "Comparison": ("views/comparison.py", "comparison"),
    "Run": ("views/run.py", "run"),
    "Replay": ("views/replay.py", "replay"),
    "Export": ("views/export.py", "export"),
}


def store_label(uri: str) -> str:
    """A local store as the path of its database file; a server or database as its URI."""
    if uri.startswith("sqlite:///"):
        return uri.removeprefix("sqlite:///").split("?", 1)[0]
    return uri


def offer_reference(uri: str) -> None:
    """On an empty store, say how to load the committed reference results, with a button."""
    if has_runs(client(uri)):
        return
    reference, runs = reference_dir(), reference_runs()
    if not runs:
        return  # no reference archive next to this checkout
    st.info(
        f"This store holds no runs yet. The {runs} runs behind REPRODUCTION.md are "
        f"archived in `{reference}`: load them with `platform import {reference}`, or here."
    )
    if st.button("Import the reference results", key="import_reference"):
        with st.spinner(f"importing {runs} runs ..."):
            try:
                report = import_archive(client(uri), reference)
            except ArchiveError as error:
                st.error(str(error))
                return
        st.cache_data.clear()
        st.success(f"imported {len(report.runs)} runs")
        st.rerun()


def main() -> None:
    st.set_page_config(page_title="swarmcomm", layout="wide")
    st.set_option("client.toolbarMode", "minimal")  # no "Deploy" button: this app is local
    pages = {
        title: st.Page(HERE / file, title=title, url_path=url, default=index == 0)
        for index, (title, (file, url)) in enumerate(PAGES.items())
    }
    current = st.navigation(list(pages.values()))
    old_link = st.query_params.get("page")  # ?page=Learning+curves&sweep=paper
    if old_link in pages and old_link != current.title:
        rest = {k: v for k, v in st.query_params.to_dict().items() if k != "page"}
        st.switch_page(pages[old_link], query_params=rest)
    st.sidebar.title("swarmcomm")
    uri = tracking_uri()
    st.sidebar.caption(f"store: {store_label(client(uri).tracking_uri)}")
    offer_reference(uri)
    current.run()


main()
