# Sphinx configuration of the study's website (built by docs/build.py into build/site).
project = "MBOLD, reproduced"
extensions = ["myst_nb"]
nb_execution_mode = "off"  # the notebooks are the executed ones of a preset's results; nothing runs here
myst_enable_extensions = ["colon_fence"]
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
html_theme = "sphinx_book_theme"  # the Jupyter Book look: the pages beside a navigation bar
html_title = project
html_theme_options = {"show_toc_level": 2, "use_download_button": True, "use_fullscreen_button": False,
                      "home_page_in_toc": True}
html_show_sourcelink = False
suppress_warnings = ["mystnb.unknown_mime_type", "myst.header"]
