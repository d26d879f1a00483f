# Sphinx configuration of the study's website (built by docs/build.py into build/site).
project = "MBOLD, reproduced"
extensions = ["myst_nb"]
nb_execution_mode = "off"  # the notebooks are the executed ones of a preset's results; nothing runs here
myst_enable_extensions = ["colon_fence"]
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
html_theme = "alabaster"
html_theme_options = {"nosidebar": False, "page_width": "1200px"}
html_show_sourcelink = False
suppress_warnings = ["mystnb.unknown_mime_type", "myst.header"]
