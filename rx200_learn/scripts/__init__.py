"""The console entry points (pyproject's ``[project.scripts]``), one module each, ``rx200_<verb>.py`` as in
``lerobot/scripts/``: each ``main()`` parses the flags, calls the library and prints the summary and exit status;
the work lives in the library modules each names. ``python -m rx200_learn.scripts.rx200_<verb>`` runs one too.
"""
