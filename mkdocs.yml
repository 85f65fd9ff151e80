site_name: terrasim
site_description: wheels on deformable soil, after T. Muro (1997); grid and particle terrains on a GPU
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
nav:
  - Getting started: index.md
  - The model: model.md
  - Scenes and keys: scenes.md
  - Soils: soils.md
  - Examples: examples.md
  - Commands: cli.md
  - Python API: api.md
  - Performance: performance.md
  - GPU and clusters: gpu.md
hooks:
  - tools/docs_reference_pages.py
exclude_docs: |
  __init__.py
plugins:
  - search
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
