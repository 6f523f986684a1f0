# The docs site: `mkdocs build --strict` (pip install ".[docs]"); .ci/run builds it, tests/test_docs.py too.
# Pages: README.md (as the home page), every docs/*.md, and an API reference page per public package,
# both added by tools/mkdocs_hooks.py. There is no `nav:` on purpose: every page of docs/ is listed.
site_name: nonholo
site_description: Motion/force tracking control of nonholonomic mechanical systems
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight
hooks:
  - tools/mkdocs_hooks.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              - tools/griffe_sphinx_roles.py:SphinxRoles
            docstring_options:
              ignore_init_summary: true
            merge_init_into_class: true
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 1
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_if_no_docstring: true
            filters: ["!^_"]
