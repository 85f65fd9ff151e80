"""terrasim's own documents, installed with the package: ``model.md``, the model the code implements (Muro 1997 as
read by this project), which code, ``--help`` texts and ``terrasim paper``'s report cite as "docs/model.md §N"."""
