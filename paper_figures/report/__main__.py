"""``python -m paper_figures.report``: the report's command line (:func:`build.main`)."""

from .build import main

if __name__ == "__main__":
    main()
