# The TEACHER build of the site: mkdocs build -f mkdocs-teacher.yml (into site-teacher/).
# Everything of mkdocs.yml (the student site), plus the pages of teacher/ (the teacher copy of
# notebook 09 with its solutions, the keys of the "try this" prompts) in a "For teachers"
# section added by docs/_hooks/teacher.py. The default build never includes teacher/.
INHERIT: mkdocs.yml
site_name: adaptivebook (teacher build)
site_dir: site-teacher
validation:
  nav:
    # the teacher pages are added to the navigation by the hook, after this check runs
    omitted_files: info
hooks:
  - docs/_hooks/optional_snippets.py
  - docs/_hooks/notebooks.py
  - docs/_hooks/math_render.py
  - docs/_hooks/site_size.py
  - docs/_hooks/copy_examples.py
  - docs/_hooks/search_text.py
  - docs/_hooks/page_rules.py
  - docs/_hooks/teacher.py
